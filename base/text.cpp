#include "base/text.h"

#include <cmath>
#include <cstdio>

namespace kdsm {

std::string number_text(long double x) {
  char text[128];  // %.0Lf of a whole number below 10^100; past that, %Lg
  if (std::isfinite(x) && x == std::floor(x) && std::fabs(x) < 1e100L) {
    std::snprintf(text, sizeof text, "%.0Lf", x);
  } else {
    std::snprintf(text, sizeof text, "%Lg", x);
  }
  return text;
}

}  // namespace kdsm
