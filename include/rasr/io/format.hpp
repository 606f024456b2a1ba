#pragma once
// Fast, exact fixed-point formatting of doubles ("%.Nf"): the decimal is the exact binary value
// rounded half to even, as printf, Python's '%.9f' and numpy produce, at a fraction of the cost
// of a general (bignum) formatter. Used for the millions of rows the tools write.
#include <cstddef>

namespace rasr::io {

// Writes the "%.<precision>f" text of `value` at `out` (no terminator) and returns the end.
// `out` needs room for 48 + precision characters. precision must be 0..17; values whose exact
// scaled form does not fit 128 bits (|value| >= 2^75) and non-finite values go through the
// general formatter with the same result.
char* format_fixed(char* out, double value, int precision);

}  // namespace rasr::io
