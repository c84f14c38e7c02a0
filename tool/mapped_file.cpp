#include "mapped_file.h"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <utility>

namespace ivm {

MappedFile::~MappedFile() { reset(); }

MappedFile::MappedFile(MappedFile&& other) noexcept { *this = std::move(other); }

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
    if (this != &other) {
        reset();
        std::swap(data_, other.data_);
        std::swap(size_, other.size_);
        std::swap(mapping_, other.mapping_);
    }
    return *this;
}

void MappedFile::reset() {
    if (mapping_) ::munmap(mapping_, size_);
    data_ = nullptr;
    size_ = 0;
    mapping_ = nullptr;
}

bool MappedFile::open(const std::string& path, std::string* error) {
    reset();
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        if (error) *error = std::string("cannot open (") + std::strerror(errno) + ")";
        return false;
    }
    struct stat st;
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        if (error) *error = S_ISDIR(st.st_mode) ? "is a directory" : "not a regular file";
        ::close(fd);
        return false;
    }
    size_ = static_cast<size_t>(st.st_size);
    if (size_ > 0) {
        void* m = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
        if (m == MAP_FAILED) {
            if (error) *error = std::string("cannot map (") + std::strerror(errno) + ")";
            ::close(fd);
            size_ = 0;
            return false;
        }
        mapping_ = m;
        data_ = static_cast<const uint8_t*>(m);
    } else {
        static const uint64_t empty = 0;  // aligned, never dereferenced
        data_ = reinterpret_cast<const uint8_t*>(&empty);
    }
    ::close(fd);
    return true;
}

}  // namespace ivm
