#pragma once

// Heading / pitch / roll (what phones and people speak) <-> world_from_cam, exactly as
// DESIGN.md §2 defines them:
//
//   world_from_cam = Rz(-heading) * B * Rx(pitch) * Rz(roll)
//   B = [[1,0,0],[0,0,1],[0,-1,0]]  (camera x, y, z at zero angles = east, down, north)
//
// heading: azimuth of the optical axis, degrees clockwise from true north, [0, 360)
// pitch:   elevation of the optical axis, degrees, positive up, [-90, 90]
// roll:    about the optical axis, degrees, positive when the image's right side goes down

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace citypose {

struct HeadingPitchRoll {
  double heading_deg = 0.0;
  double pitch_deg = 0.0;
  double roll_deg = 0.0;
};

// A unit quaternion with named fields, as on the wire. Eigen stores (x, y, z, w): convert
// through these functions, never by position.
struct QuaternionWxyz {
  double w = 1.0;
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
};

double DegToRad(double deg);
double RadToDeg(double rad);

// Rotation about the world z axis by t radians (counter-clockwise seen from above).
Eigen::Matrix3d RotationZ(double t);
// Rotation about the x axis by t radians.
Eigen::Matrix3d RotationX(double t);

Eigen::Matrix3d WorldFromCamFromHeadingPitchRoll(const HeadingPitchRoll& hpr);

// The inverse. Heading is wrapped to [0, 360), roll to (-180, 180]. At pitch +-90 (optical axis
// vertical) heading and roll are not separable: heading is then taken as 0 and the whole
// rotation about the vertical goes to roll, so the round trip of the matrix stays exact.
HeadingPitchRoll HeadingPitchRollFromWorldFromCam(const Eigen::Matrix3d& world_from_cam);

// Pitch and roll (degrees, as above) of a camera from the direction of gravity in its own axes
// (x right, y down, z forward), which is what an accelerometer at rest measures. From
// world_from_cam above, down_in_cam = cam_from_world * (0, 0, -1) = (sin r cos p, cos r cos p,
// -sin p), so pitch = asin(-z) and roll = atan2(x, y) of the normalised vector. Heading is not
// observable from gravity. False (outputs untouched) for a zero or non-finite vector.
bool PitchRollFromDownInCam(const Eigen::Vector3d& down_in_cam, double* pitch_deg,
                            double* roll_deg);

QuaternionWxyz QuaternionFromRotation(const Eigen::Matrix3d& rotation);
// Normalises the quaternion first; returns false (and leaves *rotation alone) when its norm is
// zero or not finite.
bool RotationFromQuaternion(const QuaternionWxyz& q, Eigen::Matrix3d* rotation);

// Angle of the relative rotation a^T b (axis-angle magnitude), degrees: the paper's rotation error.
double RotationAngleBetweenDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

// Angle between two unit directions, degrees in [0, 180] (acos of their clamped dot product).
double AngleBetweenDirectionsDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

// Wraps an angle in degrees to [0, 360).
double WrapDeg360(double deg);
// Wraps an angle in degrees to (-180, 180].
double WrapDeg180(double deg);

}  // namespace citypose
