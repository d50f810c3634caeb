// `clearance view` in a real browser: an in-process daemon fed the demo room (synthetic:room, all
// 60 frames), a known obstacle and a planned drone path; the view server over it; headless
// Chromium loads the page, and the test reads the DOM it built and the pixels it drew.

#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <string>
#include <thread>

#include "clearance/mapping/io/dataset.h"
#include "clearance/mapping/io/png.h"
#include "frame_message.h"
#include "service_fixture.h"
#include "support/test_support.h"
#include "view_server.h"

namespace clearance::testing {
namespace {

namespace v1 = clearance::v1;

// The browser: $CLEARANCE_CHROMIUM, else Debian's.
std::string Chromium() {
  if (const char* env = std::getenv("CLEARANCE_CHROMIUM"); env != nullptr && *env != '\0') return env;
  for (const char* path : {"/usr/bin/chromium", "/usr/bin/chromium-browser"}) {
    if (std::filesystem::exists(path)) return path;
  }
  return "";
}

// Runs headless Chromium on `url` with `what` (--dump-dom, or --screenshot=FILE); returns its stdout.
std::string RunChromium(const std::string& chromium, const std::string& dir, const std::string& url,
                        const std::string& what) {
  static int run = 0;
  const std::string profile = dir + "/profile" + std::to_string(run++);
  const std::string out = dir + "/chromium.out";
  // The flags of a closed network: no background connections, a fresh profile, software WebGL.
  const std::string cmd = "'" + chromium +
                          "' --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader "
                          "--disable-quic --no-first-run --disable-background-networking --disable-component-update "
                          "--disable-sync --window-size=1280,800 --virtual-time-budget=4000 --user-data-dir=" +
                          profile + " " + what + " '" + url + "' > " + out + " 2> " + dir + "/chromium.err";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd << "\n" << ReadFile(dir + "/chromium.err");
  return ReadFile(out);
}

std::string Attribute(const std::string& dom, const std::string& name) {
  std::smatch m;
  if (!std::regex_search(dom, m, std::regex(name + "=\"([^\"]*)\""))) return "";
  return m[1];
}

struct Rect {
  int x{0}, y{0}, w{0}, h{0};
};

// An element's rectangle "x,y,w,h" as the page reports it, 4 pixels inset (its border is not its content).
Rect ParseRect(const std::string& text) {
  Rect r;
  EXPECT_EQ(std::sscanf(text.c_str(), "%d,%d,%d,%d", &r.x, &r.y, &r.w, &r.h), 4) << "rect '" << text << "'";
  return {r.x + 4, r.y + 4, r.w - 8, r.h - 8};
}

// The fraction of pixels in `rect` (clipped to the image) whose RGB `is` accepts.
template <typename Predicate>
double Fraction(const io::ImageRgb& image, const Rect& rect, Predicate is) {
  int64_t hits = 0, total = 0;
  for (int y = std::max(0, rect.y); y < std::min(image.height, rect.y + rect.h); ++y) {
    for (int x = std::max(0, rect.x); x < std::min(image.width, rect.x + rect.w); ++x) {
      hits += is(&image.rgb[3 * (static_cast<size_t>(y) * image.width + x)]);
      ++total;
    }
  }
  return total > 0 ? double(hits) / double(total) : 0.0;
}

// The fraction of pixels in `rect` farther than 24 (in any channel) from `background`.
double DrawnFraction(const io::ImageRgb& image, const Rect& rect, const uint8_t background[3]) {
  return Fraction(image, rect, [&](const uint8_t* p) {
    bool differs = false;
    for (int c = 0; c < 3; ++c) differs |= std::abs(int(p[c]) - int(background[c])) > 24;
    return differs;
  });
}

// The fraction of pixels in `rect` that are the slice's hatched grey of unknown space.
double UnknownFraction(const io::ImageRgb& image, const Rect& rect) {
  return Fraction(image, rect,
                  [](const uint8_t* p) { return (p[0] == 110 || p[0] == 154) && p[0] == p[1] && p[1] == p[2]; });
}

TEST(Viewer, ShowsTheDemoRoomLiveInARealBrowser) {
  const std::string chromium = Chromium();
  if (chromium.empty()) {
    GTEST_SKIP() << "Chromium is not installed (apt install chromium; scripts/test.sh installs it), or set "
                    "CLEARANCE_CHROMIUM";
  }
  const std::string three = "/usr/share/javascript/three/three.min.js";
  if (!std::filesystem::exists(three)) GTEST_SKIP() << three << " is missing (apt install libjs-three)";

  auto options = ServiceFixture::DefaultOptions();
  options.map.voxel_size_m = 0.05f;
  options.map.tsdf.truncation_m = 0.15f;
  ServiceFixture f(options);
  io::DatasetOptions dataset_options;
  // Under a sanitizer every fourth frame (the same loop around the room): the daemon fuses them
  // 10-30x slower there.
  if (testing::kUnderSanitizer) dataset_options.frame_stride = 4;
  auto dataset = io::OpenDataset("synthetic:room", dataset_options);
  ASSERT_TRUE(dataset.has_value()) << dataset.error().ToString();
  int next = 0;
  v1::StreamScansReply streamed;
  const grpc::Status s = f.client().StreamScans(
      [&](v1::ScanMessage* message) {
        if (next >= (*dataset)->num_frames()) return false;
        auto frame = (*dataset)->LoadFrame(next++);
        EXPECT_TRUE(frame.has_value());
        cli::FrameToScanMessage(*frame, "viewer-test", message);
        return true;
      },
      &streamed, 300);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(streamed.scans_rejected(), 0u) << streamed.first_error();

  v1::SetObstaclesRequest obstacles;
  v1::Obstacle* box = obstacles.add_obstacles();
  box->set_id("crate");
  box->set_type(v1::PRIMITIVE_TYPE_BOX);
  box->mutable_pose()->mutable_translation_m()->set_x(-1.0);
  box->mutable_pose()->mutable_translation_m()->set_z(0.3);
  box->mutable_pose()->mutable_rotation()->set_w(1.0);
  box->mutable_half_extents_m()->set_x(0.3);
  box->mutable_half_extents_m()->set_y(0.3);
  box->mutable_half_extents_m()->set_z(0.3);
  v1::ObstaclesReply set;
  ASSERT_TRUE(f.client().SetObstacles(obstacles, &set).ok());

  // A drone (a 15 cm sphere) planned across the room: the page's last plan.
  v1::LoadRobotRequest load;
  load.set_robot_id("drone");
  load.mutable_free_sphere()->set_radius_m(0.15);
  load.mutable_free_sphere()->mutable_lower_m()->set_x(-4.5);
  load.mutable_free_sphere()->mutable_lower_m()->set_y(-3.5);
  load.mutable_free_sphere()->mutable_lower_m()->set_z(0.3);
  load.mutable_free_sphere()->mutable_upper_m()->set_x(4.5);
  load.mutable_free_sphere()->mutable_upper_m()->set_y(3.5);
  load.mutable_free_sphere()->mutable_upper_m()->set_z(2.5);
  v1::LoadRobotReply loaded;
  ASSERT_TRUE(f.client().LoadRobot(load, &loaded).ok());
  v1::MotionPlanRequest plan;
  plan.set_robot_id("drone");
  for (double v : {2.5, -1.0, 1.2}) plan.mutable_start_state()->add_position(v);
  for (double v : {2.5, -3.0, 1.2}) plan.mutable_goal_state()->add_position(v);
  plan.set_allowed_planning_time_s(2.0);
  v1::MotionPlanResponse planned;
  ASSERT_TRUE(f.client().Plan(plan, &planned).ok());
  ASSERT_EQ(planned.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << planned.message();
  v1::LastPlan last;
  ASSERT_TRUE(f.client().GetLastPlan(&last).ok());
  EXPECT_EQ(last.sequence(), 1u);
  EXPECT_EQ(last.robot_id(), "drone");
  EXPECT_EQ(last.sphere_count(), 1u);
  EXPECT_EQ(last.spheres_xyzr_f32().size(), 16u * planned.trajectory().num_waypoints());

  v1::MapInfo info;
  ASSERT_TRUE(f.client().GetMapInfo(&info).ok());

  // The view server on an ephemeral loopback port, on its own thread.
  cli::ViewOptions view;
  view.listen = "127.0.0.1:0";
  view.slice_z_m = 1.0;
  cli::ViewHandler handler(&f.client(), view);
  std::atomic<bool> stop{false};
  std::atomic<int> port{0};
  std::string error;
  std::thread server([&] {
    cli::ServeView(
        &handler, view, &stop, [&](int p) { port = p; }, &error);
  });
  for (int i = 0; i < 500 && port == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_GT(port.load(), 0) << error;
  const std::string base = "http://127.0.0.1:" + std::to_string(port.load()) + "/?still=1";
  const std::string dir = TempDir("viewer");

  // The DOM: the map version the page shows is the daemon's, and every layer arrived.
  const std::string dom = RunChromium(chromium, dir, base, "--dump-dom");
  EXPECT_EQ(Attribute(dom, "data-map-version"), std::to_string(info.map_version())) << dom.substr(0, 2000);
  std::smatch shown;
  ASSERT_TRUE(std::regex_search(dom, shown, std::regex("id=\"map-version\">([0-9]+)<")));
  EXPECT_EQ(shown[1], std::to_string(info.map_version()));
  EXPECT_GT(std::atoll(Attribute(dom, "data-mesh-triangles").c_str()), 1000);
  EXPECT_GT(std::atoll(Attribute(dom, "data-slice-samples").c_str()), 1000);
  EXPECT_EQ(Attribute(dom, "data-plan-sequence"), "1");
  EXPECT_NE(dom.find("id=\"obstacle-count\">1<"), std::string::npos);
  EXPECT_NE(dom.find("<div id=\"error\"></div>"), std::string::npos) << "the page shows an error: " << dom;
  const Rect view_rect = ParseRect(Attribute(dom, "data-view-rect"));
  const Rect slice_rect = ParseRect(Attribute(dom, "data-slice-rect"));
  ASSERT_GT(view_rect.w, 100);
  ASSERT_GT(slice_rect.w, 100);

  // The pixels, one layer at a time, so that what is drawn is that layer's.
  const uint8_t scene_background[3] = {0x10, 0x14, 0x18}, panel_background[3] = {0x26, 0x26, 0x26};
  auto shot = [&](const std::string& layers) {
    const std::string png = dir + "/" + layers + ".png";
    RunChromium(chromium, dir, base + "&layers=" + layers, "--screenshot=" + png);
    auto image = io::ReadPngRgb(png);
    EXPECT_TRUE(image.has_value()) << image.error().ToString();
    return image.has_value() ? *image : io::ImageRgb{};
  };
  // Nothing drawn: the check below does tell a drawn scene from an empty one.
  const io::ImageRgb empty = shot("none");
  EXPECT_LT(DrawnFraction(empty, view_rect, scene_background), 0.001);
  EXPECT_LT(DrawnFraction(empty, slice_rect, panel_background), 0.001);
  const io::ImageRgb mesh = shot("mesh");
  EXPECT_GT(DrawnFraction(mesh, view_rect, scene_background), 0.10);
  EXPECT_LT(DrawnFraction(mesh, slice_rect, panel_background), 0.001);
  const io::ImageRgb slice = shot("slice");
  EXPECT_GT(DrawnFraction(slice, view_rect, scene_background), 0.10);   // the slice's plane in the scene
  EXPECT_GT(DrawnFraction(slice, slice_rect, panel_background), 0.30);  // the panel's slice
  EXPECT_GT(UnknownFraction(slice, slice_rect), 0.01);                  // unknown space, hatched
  const io::ImageRgb plan_shot = shot("plan,obstacles");
  EXPECT_GT(DrawnFraction(plan_shot, view_rect, scene_background), 0.0005);

  stop = true;
  server.join();
}

}  // namespace
}  // namespace clearance::testing
