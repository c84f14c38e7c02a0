// Splitting a line of a text mesh format into whitespace-separated tokens: the OBJ and PLY readers.
// Which characters separate is the caller's: OBJ counts '\r' as blank (a CRLF file's lines keep it),
// PLY's header lines arrive without it and its body parser treats it as a line end.
#pragma once

#include <cstddef>
#include <string_view>

namespace ivm {

// Splits off the next token of *s (skipping leading blanks) and leaves *s after it; empty at the end.
template <class IsBlank>
inline std::string_view nextToken(std::string_view* s, IsBlank blank) {
    size_t i = 0;
    while (i < s->size() && blank((*s)[i])) ++i;
    size_t j = i;
    while (j < s->size() && !blank((*s)[j])) ++j;
    const std::string_view t = s->substr(i, j - i);
    s->remove_prefix(j);
    return t;
}

}  // namespace ivm
