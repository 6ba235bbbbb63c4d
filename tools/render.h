// Pictures of packings: one episode is a panel with an isometric view of the bin (each box shaded
// by its order of arrival), a top view of the height map, and a caption with the item count and the
// utilization. Several episodes make a sheet of panels side by side. `packtree render` draws them
// from a placements CSV (docs/formats.md).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/geometry.h"

namespace packtree::render {

// Panel geometry in pixels (fixed, so pictures of different runs line up).
inline constexpr int kPanelWidth = 760;
inline constexpr int kPanelHeight = 440;
inline constexpr int kCaptionHeight = 40;
inline constexpr int kIsoWidth = 460;  // left part: isometric view
inline constexpr int kTopSize = 260;   // right part: square area holding the top view
inline constexpr int kTopLeft = 480;   // x of the top-view area
inline constexpr int kTopTop = 70;     // y of the top-view area

// Where the bin of a panel lands on screen.
class PanelLayout {
 public:
  explicit PanelLayout(const Size3& bin);
  // Isometric projection of the bin point (x, y, z) (bin units) to panel pixels; the viewer looks
  // from +x, +y, +z, so the faces at x2, y2 and z2 of each box are visible.
  cv::Point2d Iso(double x, double y, double z) const;
  // Top-view pixel of the bin point (x, y): x to the right, y upward.
  cv::Point2d Top(double x, double y) const;
  const Size3& bin() const { return bin_; }

 private:
  Size3 bin_;
  double iso_scale_, iso_x0_, iso_y0_;
  double top_scale_, top_x0_, top_y0_;
};

// BGR colours, exposed so tests can predict pixels.
cv::Vec3b ArrivalColor(int32_t index, int32_t count);       // box `index` of `count`, top face
cv::Vec3b HeightColor(int32_t height, int32_t bin_height);  // top view; height 0 is the floor
inline const cv::Vec3b kBackground{255, 255, 255};
inline const cv::Vec3b kFloorColor{235, 235, 235};  // isometric floor of the bin

// One panel (kPanelWidth x kPanelHeight, CV_8UC3). Placements must lie in the bin.
cv::Mat RenderEpisode(const Size3& bin, const std::vector<Box3>& placements,
                      const std::string& caption);
// A box in any pose (the physics verifier's settled state, physics/verifier.h): centre and unit
// quaternion in bin units, its size as placed; `moved` boxes are drawn red.
struct PosedBox {
  double cx = 0, cy = 0, cz = 0;
  double qx = 0, qy = 0, qz = 0, qw = 1;
  Size3 size;
  bool moved = false;
};
// One panel like RenderEpisode's isometric view, of boxes in their poses (painted far to near by
// their centres, which is exact for the resting boxes and close for tumbled ones); the right part
// lists the moved boxes.
cv::Mat RenderPosed(const Size3& bin, const std::vector<PosedBox>& boxes,
                    const std::string& caption);

// One decision: RenderEpisode's panel of the boxes packed so far, with the leaves offered for the
// next item drawn over the top view as footprints (the scheme's in blue, the diffusion proposer's
// in orange, the chosen one filled green) and the chosen leaf as a green wireframe in the
// isometric view. Leaves must lie in the bin.
struct Leaf {
  Box3 box;
  bool proposal = false;
  bool chosen = false;
};
inline const cv::Vec3b kSchemeLeafColor{200, 110, 30};   // BGR blue
inline const cv::Vec3b kProposalLeafColor{0, 140, 255};  // BGR orange
inline const cv::Vec3b kChosenLeafColor{60, 170, 60};    // BGR green
cv::Mat RenderDecision(const Size3& bin, const std::vector<Box3>& placements,
                       const std::vector<Leaf>& leaves, const std::string& caption);

// Panels side by side ((kPanelWidth * n) x kPanelHeight).
cv::Mat RenderSheet(const std::vector<cv::Mat>& panels);

// "seq 3: 24 items, utilization 63.2%".
std::string EpisodeCaption(int64_t seq, const Size3& bin, const std::vector<Box3>& placements);

}  // namespace packtree::render
