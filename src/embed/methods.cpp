// The three methods per pose and Table 1 (methods.h).
#include "embed/methods.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>

#include "base/error.h"
#include "kernels/lbs.h"

namespace kdsm::embed {

RunnerSetup runner_setup(const build::Kdsm& kdsm, std::span<const float> rest_cloth) {
  const body::BodyMesh framed = framed_body_mesh(kdsm.body);  // the baseline's tangents
  return {kernels::build_tet_bvh(kdsm.tets.vertices, kdsm.tets.tets),
          anchor_region(framed, make_anchors(framed, rest_cloth))};
}

MethodsRunner::MethodsRunner(const build::Kdsm& kdsm, std::span<const float> rest_cloth,
                             std::span<const uint32_t> triangles, kernels::Kernels& kernels,
                             uint64_t seed, const HybridConfig& hybrid, const RunnerSetup* setup)
    : MethodsRunner(kdsm, rest_cloth, triangles, kernels, seed, hybrid,
                    setup ? *setup : runner_setup(kdsm, rest_cloth)) {}

MethodsRunner::MethodsRunner(const build::Kdsm& kdsm, std::span<const float> rest_cloth,
                             std::span<const uint32_t> triangles, kernels::Kernels& kernels,
                             uint64_t seed, const HybridConfig& hybrid, const RunnerSetup& setup)
    : kdsm_(kdsm), rest_cloth_(rest_cloth), triangles_(triangles), lbs_(*kernels.lbs),
      kernel_(*kernels.point_in_tet), jacobi_(*kernels.jacobi), region_(setup.region),
      rest_frames_(anchor_frames(region_.mesh, region_.mesh.vertices, region_.anchors)),
      body_(kdsm.body, kernels, region_.vertices), seed_(seed),
      hybrid_(hybrid), backend_(kernels.backend == kernels::Backend::kVulkan ? "vulkan" : "cpu") {
  lbs_.set_rig({kdsm.tets.vertices, kdsm.joints, kdsm.weights, kdsm.influences,
                uint32_t(kdsm.body.skeleton.size())});
  if (kernels.make_uvn) {  // Method 2's frames on the device, from the region skinned there
    uvn_ = kernels.make_uvn();
    set_uvn_rig(*uvn_, region_.mesh, region_.anchors, rest_frames_);
    const body::BodyMesh& bm = kdsm.body.mesh;
    for (uint32_t v : region_.vertices) {
      for (uint32_t k = 0; k < body::kBodyInfluences; ++k) {
        region_joints_.push_back(bm.joints[body::kBodyInfluences * size_t(v) + k]);
        region_weights_.push_back(bm.weights[body::kBodyInfluences * size_t(v) + k]);
      }
    }
    region_lbs_ = kernels.make_lbs();
    region_lbs_->set_rig({region_.mesh.vertices, region_joints_, region_weights_, body::kBodyInfluences,
                          uint32_t(kdsm.body.skeleton.size())});
  }
  bvh_nodes_ = setup.bvh.num_nodes();
  kernel_.set_mesh(kdsm.tets.tets, uint32_t(kdsm.tets.num_vertices()), setup.bvh);
  laplacian_ = morph_laplacian(hybrid, rest_cloth, triangles);
  for (size_t f = 0; f + 2 < triangles.size(); f += 3) {
    for (int c = 0; c < 3; ++c) {
      const auto e = std::minmax(triangles[f + size_t(c)], triangles[f + size_t((c + 1) % 3)]);
      edges_.emplace_back(e.first, e.second);
    }
  }
  std::sort(edges_.begin(), edges_.end());
  edges_.erase(std::unique(edges_.begin(), edges_.end()), edges_.end());
  // The rest cloth skinned as the body: each vertex skinned with the weights of each corner
  // of its Method 2 anchor's triangle (three rig vertices at its rest position), blended by
  // the anchor's barycentrics. LBS is linear in the weights, so this is the skinning by the
  // blended weights, with no cap on their count.
  const size_t np = rest_cloth.size() / 3;
  const body::BodyMesh& bm = kdsm.body.mesh;
  const uint32_t bk = uint32_t(bm.weights.size() / std::max<size_t>(bm.num_vertices(), 1));
  zero_d_.assign(3 * np, 0.0f);
  cloth_rest_.resize(9 * np);
  cloth_joints_.resize(3 * bk * np);
  cloth_weights_.resize(3 * bk * np);
  for (size_t p = 0; p < np; ++p) {
    const uint32_t f = region_.anchors.triangle[p];
    for (size_t c = 0; c < 3; ++c) {
      const size_t v = region_.vertices[region_.mesh.triangles[3 * size_t(f) + c]], r = 3 * p + c;
      std::copy_n(&rest_cloth[3 * p], 3, &cloth_rest_[3 * r]);
      std::copy_n(&bm.joints[bk * v], bk, &cloth_joints_[bk * r]);
      std::copy_n(&bm.weights[bk * v], bk, &cloth_weights_[bk * r]);
    }
  }
  cloth_lbs_ = kernels.make_lbs();
  cloth_lbs_->set_rig({cloth_rest_, cloth_joints_, cloth_weights_, bk, uint32_t(kdsm.body.skeleton.size())});
}

void MethodsRunner::accumulate(std::span<const float> um, std::span<const float> d,
                               std::span<const float> deformed, std::span<const float> gt,
                               const Embedding* rest, uint64_t pose_index, MethodStats& s) {
  const size_t np = um.size() / 3;
  if (rest) {
    const Embedding& e = *rest;
    const std::vector<float> world = apply_embedding(e, kdsm_.tets.tets, deformed);
    for (size_t p = 0; p < np; ++p) {
      if (std::isnan(um[3 * p])) continue;
      s.add_error(std::hypot(world[3 * p] - gt[3 * p], world[3 * p + 1] - gt[3 * p + 1], world[3 * p + 2] - gt[3 * p + 2]),
                  pose_index, uint32_t(p));
    }
  }
  for (const auto& [a, b] : edges_) {
    if (std::isnan(d[3 * a]) || std::isnan(d[3 * b])) continue;
    const double dd = std::hypot(d[3 * a] - d[3 * b], d[3 * a + 1] - d[3 * b + 1], d[3 * a + 2] - d[3 * b + 2]);
    if (dd > s.max_dd) {
      s.max_dd = dd;
      s.worst_pose = pose_index;
      s.worst_a = a;
      s.worst_b = b;
    }
    s.sum_dd += dd;
    ++s.edges;
  }
}

void MethodsRunner::guard(std::span<const GuardInput> poses) {
  if (!hybrid_.guard) return;
  const kernels::KernelTally query0 = kernel_.tally();
  std::vector<std::vector<uint32_t>> ids(poses.size());
  std::vector<std::vector<float>> points;  // per pose: the morphed u^m, then Method 2's
  for (size_t k = 0; k < poses.size(); ++k) {
    const HybridResult& h = *poses[k].hybrid;
    for (size_t p = 0; p < h.state.size(); ++p) {
      if (h.state[p] == HybridState::kMorphed) ids[k].push_back(uint32_t(p));
    }
    for (const std::span<const float> from : {std::span<const float>(h.um), poses[k].um2}) {
      points.emplace_back();
      for (uint32_t p : ids[k]) points.back().insert(points.back().end(), &from[3 * size_t(p)], &from[3 * size_t(p)] + 3);
    }
  }
  std::vector<std::span<const float>> sets;
  for (size_t k = 0; k < poses.size(); ++k) {
    if (ids[k].empty()) continue;
    sets.emplace_back(points[2 * k]);
    sets.emplace_back(points[2 * k + 1]);
  }
  if (sets.empty()) return;
  const std::vector<Embedding> e = embed_points_batch(kernel_, kdsm_.tets.tets, kdsm_.tets.vertices, sets);
  std::vector<std::pair<Skinned*, std::span<const uint32_t>>> asks;
  for (size_t k = 0, at = 0; k < poses.size(); ++k) {
    if (ids[k].empty()) continue;
    asks.emplace_back(poses[k].skinned, e[at].tet);
    asks.emplace_back(poses[k].skinned, e[at + 1].tet);
    at += 2;
  }
  fetch(asks);
  size_t at = 0;
  for (size_t k = 0; k < poses.size(); ++k) {
    if (ids[k].empty()) continue;
    HybridResult& h = *poses[k].hybrid;
    const std::vector<float> morph = apply_embedding(e[at], kdsm_.tets.tets, poses[k].skinned->vertices);
    const std::vector<float> method2 = apply_embedding(e[at + 1], kdsm_.tets.tets, poses[k].skinned->vertices);
    at += 2;
    for (size_t i = 0; i < ids[k].size(); ++i) {
      const size_t p = ids[k][i];
      const float* g = &poses[k].gt[3 * p];
      auto off = [&](const std::vector<float>& w) {
        return std::hypot(double(w[3 * i]) - g[0], double(w[3 * i + 1]) - g[1], double(w[3 * i + 2]) - g[2]);
      };
      if (off(method2) < off(morph)) {
        for (size_t a = 0; a < 3; ++a) {
          h.um[3 * p + a] = poses[k].um2[3 * p + a];
          h.d[3 * p + a] = h.um[3 * p + a] - rest_cloth_[3 * p + a];
        }
        ++h.guarded;
      }
    }
  }
  hybrid_guard_ += kernel_.tally() - query0;
}

void MethodsRunner::fetch(std::span<const std::pair<Skinned*, std::span<const uint32_t>>> asks) {
  const size_t nv = kdsm_.tets.num_vertices();
  const std::span<const uint32_t> tets = kdsm_.tets.tets;
  // A batch the LBS no longer holds (run() skinned a pose of its own since): every pose of
  // it is skinned again, whole, on its own.
  const bool gone = std::any_of(asks.begin(), asks.end(), [&](const auto& a) {
    return a.first->batch != 0 && a.first->batch != kept_batch_;
  });
  if (gone) {
    for (const auto& [s, unused] : asks) {
      if (s->batch == 0) continue;
      lbs_.run(s->transforms, {}, s->vertices);
      s->batch = 0;
    }
    kept_batch_ = 0;
    return;
  }
  std::vector<uint32_t> rows;
  std::vector<float*> to;
  for (const auto& [s, ask] : asks) {
    if (s->batch == 0) continue;
    for (const uint32_t t : ask) {
      for (size_t c = 0; c < 4; ++c) {
        const uint32_t v = tets[4 * size_t(t) + c];
        float* x = &s->vertices[3 * size_t(v)];
        if (!std::isnan(*x)) continue;  // fetched, or asked for already in this call
        *x = 0.0f;
        rows.push_back(uint32_t(s->slot * nv + v));
        to.push_back(x);
      }
    }
  }
  if (rows.empty()) return;
  std::vector<float> got(3 * rows.size());
  lbs_.read_rows(rows, got);
  for (size_t i = 0; i < rows.size(); ++i) std::copy_n(&got[3 * i], 3, to[i]);
}

uint64_t MethodsRunner::device_bytes_per_pose() const {
  const uint64_t v = kdsm_.tets.num_vertices(), b = region_.vertices.size(), p = rest_cloth_.size() / 3;
  const uint64_t skinned = 12 * v + 12 * b + (uvn_ ? 12 * b + 3 * 12 * p : 0);  // + the frames' body, points, o, u^m
  // The query's arrays (point_in_tet_vk.cpp): room for 4 candidates a point in the
  // candidate and parent arrays, and 8 kept by the count pass.
  const uint64_t query = 12 * v + 24 * uint64_t(bvh_nodes_) + 12 * p + 3 * 4 * (p + 1) + 4 * p * (4 + 16 + 4 + 16) +
                         8 * p * (4 + 16);
  return skinned + query;
}

void MethodsRunner::prepare(std::span<const body::Pose* const> poses, std::span<const std::span<const float>> gts,
                            std::span<const uint64_t> pose_indices) {
  // A failure part-way leaves no pose prepared, so no run() takes a pose's methods half
  // made: each pose is then computed by run() itself.
  try {
    prepare_batch(poses, gts, pose_indices);
  } catch (...) {
    prepared_.clear();
    throw;
  }
}

void MethodsRunner::prepare_batch(std::span<const body::Pose* const> poses,
                                  std::span<const std::span<const float>> gts, std::span<const uint64_t> pose_indices) {
  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  prepared_.clear();
  const size_t b = poses.size();
  if (gts.size() != b || pose_indices.size() != b) {
    throw Error("methods", ErrorKind::kInternal, "prepare: poses, ground truths and indices disagree");
  }
  if (b == 0) return;
  // The skinnings and Method 1's queries, one run each for the batch.
  const auto t0 = Clock::now();
  // The kernels' own time (the skinning, the query, the corners' reads), left out of the host stages'.
  auto kernel_ms = [&] { return lbs_.tally().host_ms + lbs_.read_tally().host_ms + kernel_.tally().host_ms; };
  const double kernel_ms0 = kernel_ms();
  std::vector<float> transforms;
  for (const body::Pose* pose : poses) body::append_skinning_transforms(kdsm_.body.skeleton, *pose, transforms);
  const size_t pose_floats = kdsm_.tets.vertices.size();
  // On a device that holds the batch's skinned KDSM, it stays there: the query reads it
  // there and counts the inverted tets there, and the host fetches only the corners its
  // stages read (Skinned).
  const bool kept = lbs_.keeps(b);
  std::vector<float> deformed;
  if (kept) {
    lbs_.run_kept(transforms);
    kept_batch_ = ++batches_kept_;
  } else {
    deformed.resize(b * pose_floats);
    lbs_.run(transforms, {}, deformed);
    kept_batch_ = 0;
  }
  std::vector<kernels::PointInTetResult> found(b);
  const kernels::KernelTally query0 = kernel_.tally();
  // Method 1 recomputes its chosen parent's barycentrics in double: the parents' tets suffice.
  kernel_.run_batch({deformed, lbs_.device_output()}, gts, {}, kernels::PointInTetWant{false, true, false, true},
                    found);
  method1_query_ += kernel_.tally() - query0;
  std::vector<Prepared*> order;
  for (size_t k = 0; k < b; ++k) {
    Prepared& p = prepared_[pose_indices[k]];
    order.push_back(&p);
    p.gt = gts[k].data();
    p.gt_size = gts[k].size();
  }
  if (kept) {  // the corners of every parent, which Method 1 and the hybrid read
    const size_t pose_transforms = transforms.size() / b;
    std::vector<std::pair<Skinned*, std::span<const uint32_t>>> asks;
    for (size_t k = 0; k < b; ++k) {
      Skinned& s = order[k]->skinned;
      s.vertices.assign(pose_floats, NAN);
      s.batch = kept_batch_;
      s.slot = k;
      s.transforms.assign(transforms.begin() + std::ptrdiff_t(k * pose_transforms),
                          transforms.begin() + std::ptrdiff_t((k + 1) * pose_transforms));
      asks.emplace_back(&s, found[k].parents.tets);
    }
    fetch(asks);
  }
  const auto t1 = Clock::now();
  const double skin_host = ms(t0, t1) - (kernel_ms() - kernel_ms0);
  // Method 2's body, skinned in one run: kept on the device where its frames run there
  // (one more run, u^m and o back), else read back for the host's frames.
  const size_t np = rest_cloth_.size() / 3;
  const bool frames_here = uvn_ && region_lbs_->keeps(b);
  std::vector<std::vector<float>> bodies;
  std::vector<float> um2, offsets2;
  if (frames_here) {
    region_lbs_->run_kept(transforms);
    um2.resize(b * 3 * np);
    if (uvn_offsets_) offsets2.resize(b * 3 * np);
    std::vector<const kernels::DeviceArray*> sent;  // the ground truth the query sent up
    for (size_t k = 0; k < b; ++k) sent.push_back(kernel_.device_points(k));
    uvn_->run({{}, region_lbs_->device_output()}, gts, offsets2, um2, sent);
  } else {
    bodies = body_.batch(poses);
  }
  const auto t2 = Clock::now();
  // Per pose: Method 1's choice and Method 2's frames on the host, the poses in parallel on
  // host_threads_ threads (the device has nothing to do meanwhile). Each pose's results
  // depend on its inputs alone, so not on the thread count.
  std::vector<double> choice_ms(b), frames_ms(b);
  std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic, 1) num_threads(host_threads_)
  for (int64_t kk = 0; kk < int64_t(b); ++kk) {
    const size_t k = size_t(kk);
    Prepared& p = *order[k];
    try {
      if (!kept) {
        p.skinned = Skinned{};
        p.skinned.vertices.assign(deformed.begin() + std::ptrdiff_t(k * pose_floats),
                                  deformed.begin() + std::ptrdiff_t((k + 1) * pose_floats));
      }
      const auto c0 = Clock::now();
      p.m.method1 = method1_from(std::move(found[k]), kdsm_.tets.tets, kdsm_.tets.vertices, p.skinned.vertices,
                                 gts[k], rest_cloth_, seed_, pose_indices[k]);
      const auto c1 = Clock::now();
      if (frames_here) {
        Method2Result& r = p.m.method2;
        r.um.assign(um2.begin() + std::ptrdiff_t(3 * np * k), um2.begin() + std::ptrdiff_t(3 * np * (k + 1)));
        if (uvn_offsets_) {
          r.offsets.assign(offsets2.begin() + std::ptrdiff_t(3 * np * k), offsets2.begin() + std::ptrdiff_t(3 * np * (k + 1)));
        }
        r.d.resize(r.um.size());
        for (size_t i = 0; i < r.um.size(); ++i) r.d[i] = r.um[i] - rest_cloth_[i];
      } else {
        p.m.method2 = run_method2(region_.mesh, bodies[k], region_.anchors, gts[k], rest_cloth_, &rest_frames_);
      }
      choice_ms[k] = ms(c0, c1);
      frames_ms[k] = ms(c1, Clock::now());
    } catch (...) {
#pragma omp critical(kdsm_methods_prepare)
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  for (size_t k = 0; k < b; ++k) {
    Prepared& p = *order[k];
    method1_choice_.add_run(choice_ms[k] + skin_host / double(b), 0.0);
    if (!frames_here) method2_frames_.add_run(frames_ms[k], 0.0);
    p.m.ms_method1 = choice_ms[k] + ms(t0, t1) / double(b);
    p.m.ms_method2 = frames_ms[k] + ms(t1, t2) / double(b);
  }
  // The hybrid of every pose, each round's morphs one batch of Jacobi sweeps.
  std::vector<HybridInputs> inputs;
  for (size_t k = 0; k < b; ++k) {
    const Prepared& p = *order[k];
    inputs.push_back({&p.m.method1.parents, p.skinned.vertices, gts[k], p.m.method2.um});
  }
  const auto h0 = Clock::now();
  const double jacobi_ms = jacobi_.tally().host_ms;
  std::vector<HybridResult> hybrid = run_hybrid_batch(hybrid_, inputs, kdsm_.tets.tets, kdsm_.tets.vertices,
                                                      rest_cloth_, triangles_, jacobi_, &laplacian_, host_threads_);
  std::vector<GuardInput> guarded;
  for (size_t k = 0; k < b; ++k) guarded.push_back({&hybrid[k], order[k]->m.method2.um, &order[k]->skinned, gts[k]});
  const double guard_ms = kernel_.tally().host_ms + lbs_.read_tally().host_ms;
  guard(guarded);
  const double hybrid_wall = ms(h0, Clock::now());
  const double validation =
      hybrid_wall - (jacobi_.tally().host_ms - jacobi_ms) - (kernel_.tally().host_ms + lbs_.read_tally().host_ms - guard_ms);
  for (size_t k = 0; k < b; ++k) {
    order[k]->m.hybrid = std::move(hybrid[k]);
    order[k]->m.ms_hybrid = hybrid_wall / double(b);
    hybrid_validation_.add_run(validation / double(b), 0.0);
  }
}

PoseMethods MethodsRunner::run(const body::Pose& pose, std::span<const float> gt, uint64_t pose_index,
                               bool errors) {
  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  // A host stage's share: its wall time less the kernel runs inside it.
  auto host = [&](kernels::KernelTally& stage, Clock::time_point a, Clock::time_point b, double kernel_ms) {
    stage.add_run(ms(a, b) - kernel_ms, 0.0);
  };
  Skinned skinned;
  std::vector<float>& deformed = skinned.vertices;
  PoseMethods m;
  const auto ready = prepared_.find(pose_index);
  if (ready != prepared_.end() && ready->second.gt == gt.data() && ready->second.gt_size == gt.size()) {
    m = std::move(ready->second.m);  // prepare() ran the three methods
    skinned = std::move(ready->second.skinned);
    prepared_.erase(ready);
  } else {
    kept_batch_ = 0;  // lbs_ skins this pose over the batch prepare() left on the device
    const auto t0 = Clock::now();
    const double lbs_ms = lbs_.tally().host_ms;
    const kernels::KernelTally query0 = kernel_.tally();
    std::vector<float> transforms;
    body::append_skinning_transforms(kdsm_.body.skeleton, pose, transforms);
    deformed.resize(kdsm_.tets.vertices.size());
    lbs_.run(transforms, {}, deformed);
    m.method1 = run_method1(kernel_, kdsm_.tets.tets, kdsm_.tets.vertices, deformed, gt, rest_cloth_, seed_,
                            pose_index);
    const kernels::KernelTally query = kernel_.tally() - query0;
    method1_query_ += query;
    const auto t1 = Clock::now();
    host(method1_choice_, t0, t1, lbs_.tally().host_ms - lbs_ms + query.host_ms);
    const double body_ms = body_.kernel().tally().host_ms;
    m.method2 = run_method2(region_.mesh, body_(pose), region_.anchors, gt, rest_cloth_, &rest_frames_);
    const auto t2 = Clock::now();
    host(method2_frames_, t1, t2, body_.kernel().tally().host_ms - body_ms);
    const double jacobi_ms = jacobi_.tally().host_ms, guard_ms = kernel_.tally().host_ms;
    m.hybrid = run_hybrid(hybrid_, m.method1.parents, kdsm_.tets.tets, kdsm_.tets.vertices, deformed, gt,
                          m.method2.um, rest_cloth_, triangles_, jacobi_, &laplacian_);
    const GuardInput one[1] = {{&m.hybrid, m.method2.um, &skinned, gt}};
    guard(one);
    const auto t3 = Clock::now();
    host(hybrid_validation_, t2, t3, jacobi_.tally().host_ms - jacobi_ms + kernel_.tally().host_ms - guard_ms);
    m.ms_method1 = ms(t0, t1);
    m.ms_method2 = ms(t1, t2);
    m.ms_hybrid = ms(t2, t3);
  }
  const auto t3 = Clock::now();
  Table1& t = m.table;
  const kernels::KernelTally embed0 = kernel_.tally();
  // The three u^m (undefined as 0) embedded in the rest KDSM in one batched query.
  std::vector<Embedding> rest;
  if (errors) {
    std::vector<std::vector<float>> defined;
    for (const std::vector<float>* um : {&m.method1.um, &m.method2.um, &m.hybrid.um}) {
      defined.emplace_back(um->begin(), um->end());
      for (float& x : defined.back()) x = std::isnan(x) ? 0.0f : x;
    }
    std::vector<std::span<const float>> sets = {defined[0], defined[1], defined[2]};
    if (!rest_embedding_) sets.push_back(rest_cloth_);  // the trivial row's, once
    rest = embed_points_batch(kernel_, kdsm_.tets.tets, kdsm_.tets.vertices, sets);
    if (!rest_embedding_) rest_embedding_ = std::move(rest[3]);
    const std::pair<Skinned*, std::span<const uint32_t>> asks[4] = {
        {&skinned, rest[0].tet}, {&skinned, rest[1].tet}, {&skinned, rest[2].tet}, {&skinned, rest_embedding_->tet}};
    fetch(asks);
  }
  const double cloth_lbs_ms = cloth_lbs_->tally().host_ms + lbs_.read_tally().host_ms;
  std::vector<float> corners;  // the body-weights row's: the rest cloth skinned as the body
  if (errors) {
    std::vector<float> transforms;
    body::append_skinning_transforms(kdsm_.body.skeleton, pose, transforms);
    corners.resize(cloth_rest_.size());
    cloth_lbs_->run(transforms, {}, corners);
  }
  // The rows' terms, each into its own MethodStats in its own order: on the host threads,
  // the same figures for any count of them.
  const int rows = errors ? 5 : 3;
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::min(host_threads_, rows))
  for (int row = 0; row < rows; ++row) {
    switch (row) {
      case 0: accumulate(m.method1.um, m.method1.d, deformed, gt, errors ? &rest[0] : nullptr, pose_index, t.method1); break;
      case 1: accumulate(m.method2.um, m.method2.d, deformed, gt, errors ? &rest[1] : nullptr, pose_index, t.method2); break;
      case 2: accumulate(m.hybrid.um, m.hybrid.d, deformed, gt, errors ? &rest[2] : nullptr, pose_index, t.hybrid); break;
      case 3:  // the trivial rows: d = 0 through the KDSM, and the body's own weights
        accumulate(rest_cloth_, zero_d_, deformed, gt, &*rest_embedding_, pose_index, t.rest_cloth);
        break;
      default:
        for (size_t p = 0; p < rest_cloth_.size() / 3; ++p) {
          double x[3] = {0, 0, 0};
          for (size_t c = 0; c < 3; ++c) {
            const double b = region_.anchors.bary[3 * p + c];
            for (size_t a = 0; a < 3; ++a) x[a] += b * double(corners[3 * (3 * p + c) + a]);
          }
          t.body_weights.add_error(std::hypot(x[0] - gt[3 * p], x[1] - gt[3 * p + 1], x[2] - gt[3 * p + 2]),
                                   pose_index, uint32_t(p));
        }
    }
  }
  for (MethodStats* s : {&t.method1, &t.method2, &t.hybrid, &t.rest_cloth, &t.body_weights}) s->close_pose();
  const kernels::KernelTally embedding = kernel_.tally() - embed0;
  table_embedding_ += embedding;
  host(table_errors_, t3, Clock::now(),
       embedding.host_ms + cloth_lbs_->tally().host_ms + lbs_.read_tally().host_ms - cloth_lbs_ms);
  if (t.hybrid.edges > 0) {
    t.worst_state_a = m.hybrid.state[t.hybrid.worst_a];
  }
  if (t.hybrid.vertices > 0) t.worst_error_state = m.hybrid.state[t.hybrid.worst_error_vertex];
  if (t.hybrid.edges > 0) {
    t.worst_state_b = m.hybrid.state[t.hybrid.worst_b];
  }
  t.poses = 1;
  t.evaluated = errors ? 1 : 0;
  t.single = m.hybrid.single;
  t.chosen = m.hybrid.chosen;
  t.validated = m.hybrid.validated;
  t.morphed = m.hybrid.morphed;
  t.guarded = m.hybrid.guarded;
  t.method1_undefined = m.method1.stats.parents[0];
  t.most_rounds = m.hybrid.rounds;
  t.morph_solves = m.hybrid.morph_solves;
  t.morph_unconverged = m.hybrid.morph_unconverged;
  t.morph_most_sweeps = m.hybrid.morph_most_sweeps;
  table_.add(t);
  m.ms_table = ms(t3, Clock::now());
  return m;
}

std::vector<kernels::StageTally> MethodsRunner::stages() const {
  kernels::KernelTally body_tally = body_.kernel().tally();
  if (region_lbs_) body_tally += region_lbs_->tally();
  return {{"KDSM skinning (LBS)", backend_, lbs_.tally()},
          {"KDSM corners read for the host stages (LBS gather)", backend_, lbs_.read_tally()},
          {"Method 1 point-in-tet (refit, query, pruning)", backend_, method1_query_},
          {"Method 1 choice", "cpu", method1_choice_},
          {"body skinning (LBS)", backend_, body_tally},
          {"Method 2 frames", "cpu", method2_frames_},
          {"Method 2 frames on the device (offsets, u^m)", backend_, uvn_ ? uvn_->tally() : kernels::KernelTally{}},
          {"Hybrid morph (Jacobi)", backend_, jacobi_.tally()},
          {"Hybrid validation", "cpu", hybrid_validation_},
          {"Hybrid guard embedding (point-in-tet)", backend_, hybrid_guard_},
          {"Table 1 embedding (point-in-tet)", backend_, table_embedding_},
          {"Table 1 body-weights skinning (LBS)", backend_, cloth_lbs_->tally()},
          {"Table 1 errors", "cpu", table_errors_}};
}

}  // namespace kdsm::embed
