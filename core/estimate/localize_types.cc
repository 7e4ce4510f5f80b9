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

const char* PositionCorrectionName(PositionCorrection c) {
  switch (c) {
    case PositionCorrection::kNotCorrected:
      return "NOT_CORRECTED";
    case PositionCorrection::kFull:
      return "FULL";
    case PositionCorrection::kAcrossFacade:
      return "ACROSS_FACADE";
  }
  return "NOT_CORRECTED";
}

}  // namespace citypose
