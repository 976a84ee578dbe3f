#include "net/infer.h"

#include <algorithm>
#include <chrono>

#include "base/error.h"
#include "cloth/pixel_image.h"
#include "dataset/pose_sampler.h"
#include "embed/embed.h"
#include "kernels/lbs.h"

namespace kdsm::net {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }
std::string backend_of(const kernels::Kernels& k) { return k.backend == kernels::Backend::kVulkan ? "vulkan" : "cpu"; }

}  // namespace

ClothDecoder::ClothDecoder(const DatasetWorld& world, uint32_t resolution, const std::string& target,
                           kernels::Kernels& kernels)
    : world_(world), body_surface_(target == "uvn"), kernel_(*kernels.point_in_tet), lbs_(*kernels.lbs),
      backend_(backend_of(kernels)) {
  map_ = cloth::make_pixel_map(world.rest_cloth, world.triangles, resolution);
  if (world.mask.empty()) {
    mask_ = cloth::coverage_mask(map_, world.rest_cloth, world.triangles);
  } else if (world.mask_resolution != resolution) {
    throw Error("infer", ErrorKind::kInput,
                world.mask_file + ": a " + std::to_string(world.mask_resolution) + "² mask for the model's " +
                    std::to_string(resolution) + "² images");
  } else {
    mask_ = world.mask;
  }
  const build::Kdsm& k = world.kdsm;
  if (body_surface_) {
    const body::BodyMesh framed = embed::framed_body_mesh(k.body);  // as the dataset's runner frames it
    region_ = embed::anchor_region(framed, embed::make_anchors(framed, world.rest_cloth));
    body_.emplace(k.body, kernels, region_.vertices);
  } else {
    kernel_.set_mesh(k.tets.tets, uint32_t(k.tets.num_vertices()), kernels::build_tet_bvh(k.tets.vertices, k.tets.tets));
    lbs_.set_rig({k.tets.vertices, k.joints, k.weights, k.influences, uint32_t(k.body.skeleton.size())});
  }
  query0_ = kernel_.tally();
  lbs0_ = lbs_.tally();
}

std::vector<float> ClothDecoder::decode(std::span<const float> image) const {
  const size_t r = map_.resolution;
  if (image.size() != 6 * r * r) {
    throw Error("infer", ErrorKind::kInput,
                "an image of " + std::to_string(image.size()) + " values for " + std::to_string(r) + "² pixel maps");
  }
  const auto t0 = Clock::now();
  cloth::PixelImage img;
  img.resolution = map_.resolution;
  img.data.assign(image.begin(), image.end());
  img.mask = mask_;  // the network predicts every pixel, but was trained on these
  std::vector<float> values = cloth::decode_pixels(map_, img);
  decode_.add_run(ms_since(t0), 0.0);
  return values;
}

std::vector<kernels::StageTally> ClothDecoder::stages() const {
  std::vector<kernels::StageTally> rows{{"decode (pixel read)", "cpu", decode_}};
  if (body_surface_) {
    rows.push_back({"body skinning (LBS)", backend_, body_->kernel().tally()});
  } else {
    rows.push_back({"rest embedding (point-in-tet)", backend_, kernel_.tally() - query0_});
    rows.push_back({"parent-tet skinning (LBS)", backend_, lbs_.tally() - lbs0_});
  }
  rows.push_back({"world positions", "cpu", assemble_});
  return rows;
}

std::vector<float> ClothDecoder::cloth(std::span<const float> values, const body::Pose& pose, InferStats* stats) {
  const std::vector<float> one[1] = {std::vector<float>(values.begin(), values.end())};
  return std::move(cloth_batch(one, {&pose, 1}, stats)[0]);
}

std::vector<std::vector<float>> ClothDecoder::cloth_batch(std::span<const std::vector<float>> values,
                                                          std::span<const body::Pose> poses, InferStats* stats) {
  const build::Kdsm& k = world_.kdsm;
  const size_t frames = poses.size();
  std::vector<std::vector<float>> out(frames);
  const auto t0 = Clock::now();
  if (body_surface_) {
    const double body_ms = body_->kernel().tally().host_ms;
    std::vector<const body::Pose*> each;
    for (const body::Pose& pose : poses) each.push_back(&pose);
    const std::vector<std::vector<float>> bodies = body_->batch(each);  // one LBS run for the frames
    for (size_t f = 0; f < frames; ++f) out[f] = embed::apply_uvn(region_.mesh, bodies[f], region_.anchors, values[f]);
    assemble_.add_run(ms_since(t0) - (body_->kernel().tally().host_ms - body_ms), 0.0);
    return out;
  }
  const double kernel_ms = kernel_.tally().host_ms + lbs_.tally().host_ms;
  const size_t nv = world_.rest_cloth.size() / 3;
  std::vector<std::vector<float>> um(frames, std::vector<float>(3 * nv));
  for (size_t f = 0; f < frames; ++f) {
    for (size_t i = 0; i < um[f].size(); ++i) um[f][i] = world_.rest_cloth[i] + values[f][i];
  }
  // Every frame's û^m in the rest KDSM in one batched query per pass.
  const std::vector<std::span<const float>> sets(um.begin(), um.end());
  const std::vector<embed::Embedding> e = embed::embed_points_batch(kernel_, k.tets.tets, k.tets.vertices, sets);
  // Skin only the parents' vertices: those of every frame, in one LBS run for the frames.
  std::vector<uint32_t> used;
  used.reserve(4 * nv);
  for (const embed::Embedding& fe : e) {
    for (uint32_t t : fe.tet) used.insert(used.end(), &k.tets.tets[4 * size_t(t)], &k.tets.tets[4 * size_t(t)] + 4);
  }
  std::sort(used.begin(), used.end());
  used.erase(std::unique(used.begin(), used.end()), used.end());
  std::vector<float> transforms;
  for (const body::Pose& pose : poses) body::append_skinning_transforms(k.body.skeleton, pose, transforms);
  std::vector<float> skinned(3 * used.size() * frames);
  lbs_.run(transforms, used, skinned);
  for (size_t f = 0; f < frames; ++f) {
    const float* frame = &skinned[3 * used.size() * f];
    out[f].assign(3 * nv, 0.0f);
    std::vector<uint32_t> mine;  // this frame's own parents' vertices (its stats)
    for (size_t p = 0; p < nv; ++p) {
      const uint32_t* tet = &k.tets.tets[4 * size_t(e[f].tet[p])];
      for (int c = 0; c < 4; ++c) {
        const size_t at = size_t(std::lower_bound(used.begin(), used.end(), tet[c]) - used.begin());
        for (int a = 0; a < 3; ++a) out[f][3 * p + size_t(a)] += e[f].bary[4 * p + size_t(c)] * frame[3 * at + size_t(a)];
        if (stats) mine.push_back(tet[c]);
      }
    }
    if (stats) {
      std::sort(mine.begin(), mine.end());
      stats[f].clamped = e[f].clamped;
      stats[f].skinned_vertices = size_t(std::unique(mine.begin(), mine.end()) - mine.begin());
    }
  }
  assemble_.add_run(ms_since(t0) - (kernel_.tally().host_ms + lbs_.tally().host_ms - kernel_ms), 0.0);
  return out;
}

namespace {

std::string target_of(const Network& n) {
  const auto it = n.info.find("target");
  return it == n.info.end() ? std::string("hybrid") : it->second;
}

}  // namespace

ClothPredictor::ClothPredictor(const Network& network, const DatasetWorld& world, kernels::Kernels& kernels)
    : world_(world),
      kernels_(kernels),
      target_(target_of(network)),
      resolution_(network.spec.resolution),
      decoder_(world, network.spec.resolution, target_, kernels),
      body_(world.kdsm.body, kernels) {
  const auto v = network.info.find("cloth_vertices");
  const size_t nv = world.rest_cloth.size() / 3;
  if (v != network.info.end() && v->second != std::to_string(nv)) {
    throw Error("infer", ErrorKind::kInput,
                "the model was trained on a cloth of " + v->second + " vertices; this dataset's cloth has " +
                    std::to_string(nv));
  }
  kernels_.conv->set_network(fold_network(network));
  conv0_ = kernels_.conv->tally();
}

std::vector<float> ClothPredictor::images(std::span<const body::Pose> poses) {
  const size_t image = 6 * size_t(resolution_) * resolution_;
  std::vector<float> x(90 * poses.size()), out(image * poses.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    const std::array<float, 90> in = dataset::network_input(world_.kdsm.body.skeleton, poses[i]);
    std::copy(in.begin(), in.end(), &x[90 * i]);
  }
  constexpr size_t kBatch = 64;
  for (size_t first = 0; first < poses.size(); first += kBatch) {
    const size_t m = std::min(kBatch, poses.size() - first);
    kernels_.conv->run(std::span(x).subspan(90 * first, 90 * m), m, std::span(out).subspan(image * first, image * m));
    forward_ms_ += kernels_.conv->last_device_ms();
  }
  return out;
}

std::vector<kernels::StageTally> ClothPredictor::stages() const {
  const std::string backend = backend_of(kernels_);
  std::vector<kernels::StageTally> rows{{"network forward (transpose conv)", backend, kernels_.conv->tally() - conv0_}};
  for (const kernels::StageTally& r : decoder_.stages()) kernels::add_stage(rows, r);
  if (body_.kernel().tally().runs) kernels::add_stage(rows, {"body skinning (LBS)", backend, body_.kernel().tally()});
  return rows;
}

std::vector<std::vector<float>> ClothPredictor::predict(std::span<const body::Pose> poses,
                                                        std::vector<InferStats>* stats) {
  const std::vector<float> img = images(poses);
  const size_t image = 6 * size_t(resolution_) * resolution_;
  std::vector<std::vector<float>> out(poses.size());
  if (stats) stats->assign(poses.size(), {});
  // Frames in batches: one batched rest embedding and one parent-tet skinning per batch.
  constexpr size_t kFrames = 64;
  for (size_t first = 0; first < poses.size(); first += kFrames) {
    const size_t m = std::min(kFrames, poses.size() - first);
    std::vector<std::vector<float>> values(m);
    for (size_t i = 0; i < m; ++i) values[i] = decoder_.decode(std::span(img).subspan(image * (first + i), image));
    std::vector<std::vector<float>> cloth =
        decoder_.cloth_batch(values, poses.subspan(first, m), stats ? stats->data() + first : nullptr);
    std::move(cloth.begin(), cloth.end(), out.begin() + std::ptrdiff_t(first));
  }
  return out;
}

}  // namespace kdsm::net
