#include "core/estimate/localize_types.h"

namespace citypose {

const char* LocalizeStatusName(LocalizeStatus status) {
  switch (status) {
    case LocalizeStatus::kLocalized:
      return "LOCALIZED";
    case LocalizeStatus::kOrientationOnly:
      return "ORIENTATION_ONLY";
    case LocalizeStatus::kSensorOnly:
      return "SENSOR_ONLY";
  }
  return "SENSOR_ONLY";
}

}  // namespace citypose
