// Reading the mapped sections: the IVMR payload as floats and the CLUS payload as 32-bit words,
// indexed with the layout constants of loader/ivm.h (included by the kernel with IVM_GLSL defined).
// The including kernel declares `records` (float[]) and `clusters` (uint[]) buffers.
#ifndef IVM_RECORD_ACCESS_GLSL
#define IVM_RECORD_ACCESS_GLSL

// Rows r0, r1, r2 and q' of record `slot`; `record_floats` is 12 (IVM12) or 9 (IVM9).
void ivmLoadRecord(uint slot, uint record_floats, out vec3 r0, out vec3 r1, out vec3 r2, out vec3 q) {
    const uint b = slot * record_floats;
    if (record_floats == IVM_RECORD_IVM12_FLOATS) {
        r0 = vec3(records[b + 0u], records[b + 1u], records[b + 2u]);
        r1 = vec3(records[b + 4u], records[b + 5u], records[b + 6u]);
        r2 = vec3(records[b + 8u], records[b + 9u], records[b + 10u]);
        q = vec3(records[b + 3u], records[b + 7u], records[b + 11u]);
    } else {
        r0 = vec3(records[b + 0u], records[b + 1u], records[b + 2u]);
        r1 = vec3(records[b + 3u], records[b + 4u], records[b + 5u]);
        r2 = vec3(records[b + 6u], records[b + 7u], records[b + 8u]);
        q = ivmRecordQ(r0, r1, r2);
    }
}

uint ivmClusterWord(uint cluster, uint byte_offset) { return clusters[cluster * (IVM_CLUS_STRIDE / 4u) + byte_offset / 4u]; }

// The cluster's float64 origin (little-endian: low word first).
dvec3 ivmClusterOrigin(uint c) {
    return dvec3(packDouble2x32(uvec2(ivmClusterWord(c, IVM_CLUS_ORIGIN_OFFSET + 0u), ivmClusterWord(c, IVM_CLUS_ORIGIN_OFFSET + 4u))),
                 packDouble2x32(uvec2(ivmClusterWord(c, IVM_CLUS_ORIGIN_OFFSET + 8u), ivmClusterWord(c, IVM_CLUS_ORIGIN_OFFSET + 12u))),
                 packDouble2x32(uvec2(ivmClusterWord(c, IVM_CLUS_ORIGIN_OFFSET + 16u), ivmClusterWord(c, IVM_CLUS_ORIGIN_OFFSET + 20u))));
}

vec3 ivmClusterBound(uint c, uint byte_offset) {
    return vec3(uintBitsToFloat(ivmClusterWord(c, byte_offset)), uintBitsToFloat(ivmClusterWord(c, byte_offset + 4u)),
                uintBitsToFloat(ivmClusterWord(c, byte_offset + 8u)));
}

#endif
