#pragma once
// Text for messages, shared by every layer.

#include <string>

namespace kdsm {

// A number read from a file, for a message: a whole number in full (2^96 as
// "79228162514264337593543950336"), any other as %Lg ("0.5", "inf"). A file's claim can be
// past every integer type, where converting it to one for the message would be undefined.
std::string number_text(long double x);

}  // namespace kdsm
