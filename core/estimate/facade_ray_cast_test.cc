#include "core/estimate/facade_ray_cast.h"

#include <gtest/gtest.h>

#include "core/map/tile_test_util.h"

namespace citypose {
namespace {

constexpr double kLat = 48.41;
constexpr double kLon = 8.69;

Building MakeBuilding(uint32_t index, const std::vector<Eigen::Vector2d>& footprint,
                      double height_m) {
  return testing::MakeEnuBuilding(LocalEnuFrame(kLat, kLon), index, footprint, height_m);
}

// A 5 m kiosk 10 m north of the camera in front of a 30 m tower whose south wall is diagonal.
class FacadeRayCastTest : public ::testing::Test {
 protected:
  void SetUp() override {
    buildings_ = {
        MakeBuilding(0, {{-5.0, 10.0}, {5.0, 10.0}, {5.0, 14.0}, {-5.0, 14.0}}, 5.0),
        MakeBuilding(1, {{-20.0, 25.0}, {20.0, 35.0}, {20.0, 50.0}, {-20.0, 50.0}}, 30.0)};
    std::vector<const Building*> pointers = {&buildings_[0], &buildings_[1]};
    LocalMapOptions options;
    StatusOr<LocalMap> map = BuildLocalMap(LocalEnuFrame(kLat, kLon), pointers, options);
    ASSERT_TRUE(map.ok()) << map.status().ToString();
    map_.emplace(std::move(map).value());
  }
  std::vector<Building> buildings_;
  std::optional<LocalMap> map_;
};

TEST_F(FacadeRayCastTest, LowRaysMeetTheKioskHighRaysTheTowerBehindIt) {
  const FacadeRayCast cast = MakeFacadeRayCast(*map_, {0.0, 0.0, 1.6});
  const std::optional<Eigen::Vector2d> low = cast({0.0, 1.0, 0.1});  // 2.6 m up at the kiosk
  ASSERT_TRUE(low.has_value());
  EXPECT_NEAR(low->x(), 0.0, 1e-9);
  EXPECT_NEAR(low->y(), -1.0, 1e-9);
  const std::optional<Eigen::Vector2d> high = cast({0.0, 1.0, 0.8});  // 9.6 m up at the kiosk
  ASSERT_TRUE(high.has_value());
  const Eigen::Vector2d tower = Eigen::Vector2d(10.0, -40.0).normalized();
  EXPECT_NEAR(high->x(), tower.x(), 1e-9);
  EXPECT_NEAR(high->y(), tower.y(), 1e-9);
}

TEST_F(FacadeRayCastTest, SkyAndBackFacesGiveNothingOrTheFrontWall) {
  const FacadeRayCast cast = MakeFacadeRayCast(*map_, {0.0, 0.0, 1.6});
  EXPECT_FALSE(cast({0.0, -1.0, 0.0}).has_value());  // south: no building
  EXPECT_FALSE(cast({0.0, 0.0, 1.0}).has_value());   // straight up
  // Over every roof: the first front face is the best guess (map heights are estimates).
  const std::optional<Eigen::Vector2d> over = cast({0.0, 1.0, 5.0});
  ASSERT_TRUE(over.has_value());
  EXPECT_NEAR(over->y(), -1.0, 1e-9);
}

}  // namespace
}  // namespace citypose
