#include "model/observation.h"

#include <algorithm>
#include <cstring>

namespace packtree::model {

StateView View(const Environment& env) {
  const PackingState& st = env.state();
  StateView v;
  v.num_boxes = st.num_boxes();
  v.box_x = st.box_x();
  v.box_y = st.box_y();
  v.box_z = st.box_z();
  v.box_l = st.box_l();
  v.box_w = st.box_w();
  v.box_h = st.box_h();
  v.box_density = st.box_density();
  SetLeaves(env.candidates(), &v);
  v.item = env.current_item();
  return v;
}

void SetLeaves(const CandidateSet& c, StateView* v) {
  v->num_candidates = c.n;
  v->cand_x = c.x.data();
  v->cand_y = c.y.data();
  v->cand_z = c.z.data();
  v->cand_l = c.l.data();
  v->cand_w = c.w.data();
  v->cand_h = c.h.data();
  v->cand_orientation = c.orientation.data();
  v->cand_source = c.source.data();
  v->cand_support = c.support.data();
  v->cand_gap = c.gap.data();
}

void AllocateObservation(int32_t n, int32_t max_boxes, int32_t max_candidates,
                         BatchObservation* obs, int32_t cand_dim) {
  PACKTREE_CHECK(cand_dim == kCandFeatures || cand_dim == kCandFeaturesWithOrigin);
  obs->cand_dim = cand_dim;
  const int64_t boxes = int64_t{n} * max_boxes;
  const int64_t cands = int64_t{n} * max_candidates;
  obs->num_states = n;
  obs->node_offsets.assign(n + 1, 0);
  obs->box_offsets.assign(n + 1, 0);
  obs->cand_offsets.assign(n + 1, 0);
  obs->box_features.resize(boxes * kBoxFeatures);
  obs->box_node.resize(boxes);
  obs->cand_features.resize(cands * cand_dim);
  obs->cand_node.resize(cands);
  obs->cand_source.resize(cands);
  obs->item_features.resize(int64_t{n} * kItemFeatures);
  obs->item_node.resize(n);
  obs->positions.resize((boxes + cands + n) * 3);
}

void SliceObservation(const BatchObservation& src, int32_t first, int32_t count,
                      BatchObservation* dst) {
  PACKTREE_CHECK(first >= 0 && count >= 0 && first + count <= src.num_states);
  PACKTREE_CHECK(dst->cand_dim == src.cand_dim);
  PACKTREE_CHECK(static_cast<int32_t>(dst->node_offsets.size()) >= count + 1);
  const int32_t n0 = src.node_offsets[first], b0 = src.box_offsets[first],
                c0 = src.cand_offsets[first];
  const int32_t nodes = src.node_offsets[first + count] - n0;
  const int32_t boxes = src.box_offsets[first + count] - b0;
  const int32_t cands = src.cand_offsets[first + count] - c0;
  PACKTREE_CHECK(static_cast<int64_t>(dst->box_node.size()) >= boxes &&
                 static_cast<int64_t>(dst->cand_node.size()) >= cands &&
                 static_cast<int64_t>(dst->positions.size()) >= int64_t{nodes} * 3);
  for (int32_t b = 0; b <= count; ++b) {
    dst->node_offsets[b] = src.node_offsets[first + b] - n0;
    dst->box_offsets[b] = src.box_offsets[first + b] - b0;
    dst->cand_offsets[b] = src.cand_offsets[first + b] - c0;
  }
  const auto copy = [](const auto& from, int64_t begin, int64_t n, auto& to) {
    std::copy_n(from.begin() + begin, n, to.begin());
  };
  copy(src.box_features, int64_t{b0} * kBoxFeatures, int64_t{boxes} * kBoxFeatures,
       dst->box_features);
  copy(src.cand_features, int64_t{c0} * src.cand_dim, int64_t{cands} * src.cand_dim,
       dst->cand_features);
  if (!src.cand_source.empty() && !dst->cand_source.empty())
    copy(src.cand_source, c0, cands, dst->cand_source);
  copy(src.item_features, int64_t{first} * kItemFeatures, int64_t{count} * kItemFeatures,
       dst->item_features);
  copy(src.positions, int64_t{n0} * 3, int64_t{nodes} * 3, dst->positions);
  for (int32_t i = 0; i < boxes; ++i) dst->box_node[i] = src.box_node[b0 + i] - n0;
  for (int32_t i = 0; i < cands; ++i) dst->cand_node[i] = src.cand_node[c0 + i] - n0;
  for (int32_t b = 0; b < count; ++b) dst->item_node[b] = src.item_node[first + b] - n0;
  dst->num_states = count;
  dst->num_nodes = nodes;
  dst->num_boxes = boxes;
  dst->num_candidates = cands;
}

void LayoutObservation(int32_t n, const int32_t* num_boxes, const int32_t* num_candidates,
                       BatchObservation* obs) {
  int32_t nodes = 0, boxes = 0, cands = 0;
  for (int32_t b = 0; b < n; ++b) {
    obs->node_offsets[b] = nodes;
    obs->box_offsets[b] = boxes;
    obs->cand_offsets[b] = cands;
    boxes += num_boxes[b];
    cands += num_candidates[b];
    nodes += num_boxes[b] + num_candidates[b] + 1;
  }
  obs->num_states = n;
  obs->node_offsets[n] = nodes;
  obs->box_offsets[n] = boxes;
  obs->cand_offsets[n] = cands;
  obs->num_nodes = nodes;
  obs->num_boxes = boxes;
  obs->num_candidates = cands;
}

void WriteStateRows(const Size3& bin, int32_t b, const StateView& v, BatchObservation* obs) {
  const float sx = 1.0f / bin.l, sy = 1.0f / bin.w, sz = 1.0f / bin.h;
  const float inv_volume = 1.0f / static_cast<float>(bin.Volume());
  int32_t node = obs->node_offsets[b];
  float* pos = obs->positions.data() + int64_t{node} * 3;
  float* bf = obs->box_features.data() + int64_t{obs->box_offsets[b]} * kBoxFeatures;
  int32_t* bn = obs->box_node.data() + obs->box_offsets[b];
  for (int32_t i = 0; i < v.num_boxes; ++i, bf += kBoxFeatures, pos += 3) {
    const int32_t x = v.box_x[i], y = v.box_y[i], z = v.box_z[i];
    const int32_t l = v.box_l[i], w = v.box_w[i], h = v.box_h[i];
    bf[0] = x * sx;
    bf[1] = y * sy;
    bf[2] = z * sz;
    bf[3] = (x + l) * sx;
    bf[4] = (y + w) * sy;
    bf[5] = (z + h) * sz;
    bf[6] = v.box_density[i];
    bf[7] = static_cast<float>(int64_t{l} * w * h) * inv_volume;
    pos[0] = x + 0.5f * l;
    pos[1] = y + 0.5f * w;
    pos[2] = z + 0.5f * h;
    bn[i] = node++;
  }
  const int32_t cd = obs->cand_dim;
  float* cf = obs->cand_features.data() + int64_t{obs->cand_offsets[b]} * cd;
  int32_t* cn = obs->cand_node.data() + obs->cand_offsets[b];
  if (!obs->cand_source.empty()) {  // an observation sized by AllocateObservation
    uint8_t* cs = obs->cand_source.data() + obs->cand_offsets[b];
    if (v.cand_source)
      std::memcpy(cs, v.cand_source, static_cast<size_t>(v.num_candidates));
    else
      std::memset(cs, 0, static_cast<size_t>(v.num_candidates));
  }
  for (int32_t i = 0; i < v.num_candidates; ++i, cf += cd, pos += 3) {
    const int32_t x = v.cand_x[i], y = v.cand_y[i], z = v.cand_z[i];
    const int32_t l = v.cand_l[i], w = v.cand_w[i], h = v.cand_h[i];
    cf[0] = x * sx;
    cf[1] = y * sy;
    cf[2] = z * sz;
    cf[3] = (x + l) * sx;
    cf[4] = (y + w) * sy;
    cf[5] = (z + h) * sz;
    cf[6] = v.cand_orientation[i] != 0 ? 1.0f : 0.0f;
    cf[7] = static_cast<float>(int64_t{l} * w * h) * inv_volume;
    cf[8] = v.cand_support[i];
    cf[9] = v.cand_gap[i];
    if (cd > kCandFeatures)
      cf[kCandFeatures] =
          v.cand_source && v.cand_source[i] == static_cast<uint8_t>(CandidateSource::kProposer)
              ? 1.0f
              : 0.0f;
    pos[0] = x + 0.5f * l;
    pos[1] = y + 0.5f * w;
    pos[2] = z + 0.5f * h;
    cn[i] = node++;
  }
  float* it = obs->item_features.data() + int64_t{b} * kItemFeatures;
  it[0] = v.item.size.l * sx;
  it[1] = v.item.size.w * sy;
  it[2] = v.item.size.h * sz;
  it[3] = v.item.density;
  // The incoming item sits above the middle of the bin, where items arrive.
  pos[0] = 0.5f * bin.l;
  pos[1] = 0.5f * bin.w;
  pos[2] = static_cast<float>(bin.h);
  obs->item_node[b] = node;
}

}  // namespace packtree::model
