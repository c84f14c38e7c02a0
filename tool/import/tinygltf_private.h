// tinygltf, compiled into ivm under its own namespace (ivm_tinygltf). Include this, never
// <tiny_gltf.h> directly, from the glTF importer.
//
// Why not Debian's libtinygltf.so: Debian 12's libdraco.so.7 (1.5.5, built with the transcoder)
// exports its own, older copy of tinygltf's implementation under the same symbol names
// (tinygltf::TinyGLTF::LoadBinaryFromMemory, SetFsCallbacks, ...) with a different TinyGLTF class
// layout. Whichever library comes first in the link wins; with draco first (as ivm_core links
// them) the 2.7 header's inline constructor/destructor meet draco's member functions and the
// destructor frees a garbage pointer ("free(): invalid pointer"). Renaming the namespace with a
// macro gives symbols neither library defines, so link order no longer matters.
// (tinygltf_impl.cpp holds the one TINYGLTF_IMPLEMENTATION.)
#pragma once

#define tinygltf ivm_tinygltf
#ifndef TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE        // images are never decoded (a no-op loader is installed)
#endif
#ifndef TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#endif
#ifndef TINYGLTF_NO_EXTERNAL_IMAGE
#define TINYGLTF_NO_EXTERNAL_IMAGE   // external image files are not even read
#endif
#include <tiny_gltf.h>
