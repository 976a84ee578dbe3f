// Vulkan backend of the point-in-tet query (point_in_tet_vk.h): uploads, binds, dispatches,
// reads back. The arithmetic lives in compute_shaders/point_in_tet_*.comp and mirrors
// point_in_tet.cpp / point_in_tet_cpu.cpp operation for operation.
//
// Where each step runs, and why:
//   refit   device, one dispatch per level in the one command buffer;
//   count   device, keeping each point's first kNear candidates for fill; the prefix sum
//           of the counts on the device too (three dispatches), so the host need not read
//           the counts back between count and fill;
//   fill    device, each point inserting its hits in tet order (the CPU sorts them after):
//           a point of at most kNear copies what count kept, a longer one traverses again;
//   prune   device, one invocation per point (lists are a handful of tets);
//   inverted tets (when asked)  device, in the refit's leaves from the corners they read
//           (point_in_tet_refit_count: doubles, where the device has them); else on the host
//           from the host's vertices;
//   host    sizes the candidate arrays before the total is known (grown and filled again
//           in a second submit when a run does not fit), compacts the pruned ranges.
// Arrays are bound whole: sizes past maxStorageBufferRange (or max_binding_bytes) throw
// kUnsupported rather than being chunked (the sample needs a few MiB).
#include "kernels/point_in_tet_vk.h"

#include <algorithm>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "base/error.h"
#include "kernels/vk/buffer.h"
#include "kernels/vk/command_stream.h"
#include "kernels/vk/context.h"
#include "kernels/vk/pipeline.h"
#include "point_in_tet_prune_spv.h"
#include "point_in_tet_query_spv.h"
#include "point_in_tet_refit_count_spv.h"
#include "point_in_tet_refit_spv.h"
#include "point_in_tet_scan_spv.h"

namespace kdsm::kernels {
namespace {

uint64_t div_up(uint64_t a, uint64_t b) { return (a + b - 1) / b; }

constexpr uint32_t kScanItems = 8;     // counts per invocation (constant_id 2 of the scan)
constexpr uint32_t kMaxBvhDepth = 62;  // the shaders' traversal stack holds 64 nodes
constexpr uint64_t kEntryBytes = 16;   // the widest per-entry array: 4 barycentrics
// Candidates a point's count pass keeps for fill (constant_id 3 of the query): a point with
// at most this many is traversed once. The sample's points have ~1.06 a pose.
constexpr uint32_t kNear = 8;

// A refit: the vertices it reads, the boxes it writes, and the inverted-tet counter it adds
// to (-1: none).
struct RefitJob {
  vk::BufferRange vertices, boxes;
  int32_t count_slot = -1;
};

// One pipeline and the descriptor sets of its runs.
struct Stage {
  Stage(vk::Context& context, const char* name, std::span<const uint32_t> spirv, uint32_t buffers,
        uint32_t push_bytes, uint32_t workgroup_size, std::vector<uint32_t> specialization)
      : constants(std::move(specialization)),
        pipeline(context,
                 vk::PipelineSpec{name, spirv, buffers, 0, push_bytes, workgroup_size, constants}),
        sets(context, pipeline) {}
  std::vector<uint32_t> constants;
  vk::ComputePipeline pipeline;
  vk::DescriptorSets sets;
};

// The per-pose arrays of a run: one slot per pose of a batch (run() uses slot 0).
struct Slot {
  explicit Slot(vk::Context& c)
      : vertices(c), points(c), boxes(c), counts(c), block_sums(c), offsets(c), near_tets(c), near_bary(c),
        cand_tets(c), cand_bary(c),
        parent_tets(c), parent_bary(c), parent_counts(c) {}
  vk::StorageArray vertices, points, boxes, counts, block_sums, offsets, near_tets, near_bary;
  vk::StorageArray cand_tets, cand_bary, parent_tets, parent_bary, parent_counts;
  vk::BufferRange vertex_range;  // the vertices the refit and the query read (maybe another slot's)
  vk::BufferRange box_range;     // the boxes the query reads (maybe another slot's, or the kept ones)
  uint64_t np = 0;
  uint64_t point_bytes = 4, count_bytes = 4, offset_bytes = 4, block_bytes = 4, near_entries = 1;
  uint32_t num_blocks = 0;
  // Candidate entries this run makes room for, binds and reads back: 4 a point (or the
  // kernel's initial_capacity), what the run found on a second submit. A slot serves
  // queries of every size (the cloth's 7 696 points, the guard's few dozen), so each run
  // reads back its own room, not the largest so far. The arrays grow, never shrink.
  uint64_t capacity = 0;
  // Download targets (sized before recording: the copies land there after the wait).
  std::vector<uint32_t> host_offsets, host_cand_tets, host_parent_tets, host_parent_counts;
  std::vector<float> host_cand_bary, host_parent_bary;
};

class VkPointInTetKernel final : public PointInTetKernel {
 public:
  VkPointInTetKernel(vk::Context& context, const PointInTetVkOptions& options)
      : context_(context),
        workgroup_size_(options.workgroup_size ? options.workgroup_size
                                               : vk::default_workgroup_size(context)),
        initial_capacity_(options.initial_capacity),
        refit_(context, "point_in_tet_refit", kPointInTetRefitSpv, 5, sizeof(PointInTetRefitParams),
               workgroup_size_, {}),
        count_(context, "point_in_tet_query (count)", kPointInTetQuerySpv, 12,
               sizeof(PointInTetQueryParams), workgroup_size_, {0, kNear}),
        fill_(context, "point_in_tet_query (fill)", kPointInTetQuerySpv, 12,
              sizeof(PointInTetQueryParams), workgroup_size_, {1, kNear}),
        scan_(context, "point_in_tet_scan", kPointInTetScanSpv, 3, sizeof(PointInTetScanParams),
              workgroup_size_, {kScanItems}),
        prune_(context, "point_in_tet_prune", kPointInTetPruneSpv, 7, sizeof(PointInTetPruneParams),
               workgroup_size_, {}),
        stream_(context),
        tets_(context),
        leaf_tets_(context),
        nodes_(context),
        kept_vertices_(context),
        inverted_counts_(context) {
    const uint64_t device_range = context.properties().max_storage_buffer_range;
    max_binding_ = options.max_binding_bytes ? std::min(options.max_binding_bytes, device_range)
                                             : device_range;
  }

  std::string_view backend_name() const override { return "vulkan"; }
  PointInTetVkStats stats() const { return stats_; }

  std::vector<float> refit_only(std::span<const float> vertices, float margin) {
    if (vertices.size() != size_t(num_vertices_) * 3) {
      throw Error("embed", ErrorKind::kInput, "point-in-tet refit: wrong vertex count");
    }
    std::vector<float> boxes(num_nodes_ * 6);
    if (num_tets_ == 0) return boxes;
    Slot& s = slot(0);
    reserve_pose(s, 0);
    stream_.begin();
    refit_.sets.reset();
    upload_vertices(s, vertices.data());
    const RefitJob job[1] = {{s.vertex_range, whole(s.boxes, num_nodes_ * 24)}};
    record_refit(job, margin);
    stream_.download(s.boxes, 0, boxes.data(), boxes.size() * sizeof(float));
    stream_.submit_and_wait();
    return boxes;
  }

 protected:
  void do_set_mesh(std::span<const uint32_t> tets, const TetBvh& bvh) override {
    if (bvh.depth() > kMaxBvhDepth) {
      throw Error("embed", ErrorKind::kUnsupported,
                  "point-in-tet: a BVH of depth " + std::to_string(bvh.depth()) +
                      " is deeper than the shader's traversal stack (" +
                      std::to_string(kMaxBvhDepth) + ")");
    }
    check_binding("tets", tets.size_bytes());
    check_binding("BVH boxes", bvh.num_nodes() * 24);
    std::vector<uint32_t> nodes(2 * bvh.num_nodes());
    for (size_t n = 0; n < bvh.num_nodes(); ++n) {
      nodes[2 * n] = bvh.first[n];
      nodes[2 * n + 1] = bvh.count[n];
    }
    level_start_ = bvh.level_start;
    kept_host_.clear();
    kept_boxes_.clear();
    num_nodes_ = bvh.num_nodes();
    tets_bytes_ = std::max<uint64_t>(4, tets.size_bytes());
    leaf_bytes_ = std::max<uint64_t>(4, bvh.leaf_tets.size() * 4);
    nodes_bytes_ = std::max<uint64_t>(4, nodes.size() * 4);
    tets_.reserve(tets_bytes_);
    leaf_tets_.reserve(leaf_bytes_);
    nodes_.reserve(nodes_bytes_);
    stream_.begin();
    stream_.upload(tets_, 0, tets.data(), tets.size_bytes());
    stream_.upload(leaf_tets_, 0, bvh.leaf_tets.data(), bvh.leaf_tets.size() * 4);
    stream_.upload(nodes_, 0, nodes.data(), nodes.size() * 4);
    stream_.submit_and_wait();
  }

  void do_run(std::span<const float> vertices, std::span<const float> points,
              const PointInTetParams& params, TetCandidates* candidates,
              TetCandidates* parents) override {
    const std::span<const float> one[1] = {points};
    PointInTetResult r;
    run_slots(BatchVertices{vertices}, one, params, PointInTetWant{candidates != nullptr, parents != nullptr},
              {&r, 1});
    if (candidates) *candidates = std::move(r.candidates);
    if (parents) *parents = std::move(r.parents);
  }

  void do_run_batch(const BatchVertices& vertices, std::span<const std::span<const float>> points,
                    const PointInTetParams& params, const PointInTetWant& want,
                    std::span<PointInTetResult> results) override {
    run_slots(vertices, points, params, want, results);
  }

  const DeviceArray* device_points(size_t b) const override {
    return b < points_on_device_.size() && points_on_device_[b].bytes() ? &points_on_device_[b] : nullptr;
  }

 private:
  // Every pose of the batch in slot b, all recorded in one command buffer phase by phase
  // (each phase's dispatches for every slot, then one barrier), one submit; a second for
  // the slots whose candidates overflowed their arrays.
  void run_slots(const BatchVertices& vertices, std::span<const std::span<const float>> points,
                 const PointInTetParams& params, const PointInTetWant& want, std::span<PointInTetResult> results) {
    const vk::StreamTally tallied(stream_, tally_);
    stats_ = {};
    last_device_ms_ = 0.0;
    points_on_device_.assign(points.size(), vk::DeviceRange{});
    const uint64_t pose_bytes = uint64_t(num_vertices_) * 12;
    const bool shared = vertices.floats() * 4 == pose_bytes;
    const vk::DeviceRange* resident = vk::on_device(vertices.device, context_);
    if (!resident && vertices.host.empty()) {
      throw Error("embed", ErrorKind::kInternal, "point-in-tet batch: vertices on another device and none on the host");
    }
    // The inverted-tet count in the shader needs doubles; without them, the host's vertices.
    const bool count_here = want.inverted_tets && num_tets_ > 0 && context_.properties().shader_float64;
    if (want.inverted_tets && !count_here && num_tets_ > 0 && vertices.host.empty()) {
      throw Error("embed", ErrorKind::kUnsupported,
                  "point-in-tet: the device has no doubles in shaders for the inverted-tet count, and the host no "
                  "vertices");
    }
    auto host_count = [&](size_t b) {
      if (!want.inverted_tets || num_tets_ == 0) return size_t(0);
      if (vertices.host.empty()) {
        throw Error("embed", ErrorKind::kInternal, "point-in-tet batch: an inverted-tet count for a pose of no points");
      }
      return count_inverted_tets(mesh_tets_, vertices.host.subspan(shared ? 0 : b * pose_bytes / 4, pose_bytes / 4));
    };
    std::vector<size_t> active;  // the slots with points to find
    for (size_t b = 0; b < points.size(); ++b) {
      const uint64_t np = points[b].size() / 3;
      if (np == 0 || num_tets_ == 0) {  // nothing to find: every list empty
        results[b] = PointInTetResult{TetCandidates{std::vector<uint32_t>(np + 1, 0), {}, {}}, {}};
        if (want.parents) results[b].parents = results[b].candidates;
        results[b].inverted_tets = host_count(b);
        continue;
      }
      Slot& s = slot(b);
      s.num_blocks = uint32_t(div_up(np, uint64_t(workgroup_size_) * kScanItems));
      if (s.num_blocks > context_.properties().max_workgroup_count_x || np >= UINT32_MAX) {
        throw Error("embed", ErrorKind::kUnsupported,
                    "point-in-tet: " + std::to_string(np) +
                        " points exceed the device scan's "
                        "workgroup count limit");
      }
      check_binding("vertices", pose_bytes);
      check_binding("points", points[b].size_bytes());
      check_binding("kept candidates", np * kNear * 16);
      const uint64_t max_entries = max_binding_ / kEntryBytes;
      s.capacity = std::min<uint64_t>(max_entries,
                                      std::max<uint64_t>(1, initial_capacity_ ? initial_capacity_ : 4 * np));
      reserve_pose(s, np);
      reserve_entries(s);
      active.push_back(b);
    }
    if (active.empty()) return;

    // Submit 1: everything; normally the only one.
    stream_.begin();
    for (Stage* st : {&refit_, &count_, &fill_, &scan_, &prune_}) st->sets.reset();
    if (refit_count_) refit_count_->sets.reset();
    // The boxes: one refit per distinct vertex array. Poses that share host vertices (the
    // rest KDSM of the hybrid's guard and of Table 1) use the kept vertices, uploaded again
    // only when they differ from the last such run's, and the kept boxes of the margin
    // (embed_points widens it for points outside every tet), refit once per margin.
    std::vector<RefitJob> refits;
    const bool keep = shared && !resident;
    KeptBoxes* boxes = nullptr;
    if (keep) {
      if (!std::equal(kept_host_.begin(), kept_host_.end(), vertices.host.begin(), vertices.host.end())) {
        kept_host_.clear();  // until the upload has run
        kept_boxes_.clear();
        kept_vertices_.reserve(std::max<uint64_t>(4, pose_bytes));
        stream_.upload(kept_vertices_, 0, vertices.host.data(), pose_bytes);
      }
      for (KeptBoxes& k : kept_boxes_) {
        if (k.margin == params.margin && k.valid) boxes = &k;
      }
      if (!boxes) {
        if (kept_boxes_.size() >= kMaxKeptMargins) kept_boxes_.erase(kept_boxes_.begin());
        boxes = &kept_boxes_.emplace_back(KeptBoxes{params.margin, false, vk::StorageArray(context_)});
        boxes->boxes.reserve(std::max<uint64_t>(4, num_nodes_ * 24));
        refits.push_back({whole(kept_vertices_, pose_bytes), whole(boxes->boxes, num_nodes_ * 24)});
      }
    }
    for (const size_t b : active) {
      Slot& s = slot(b);
      s.host_offsets.assign(s.np + 1, 0);
      if (keep) {
        s.vertex_range = whole(kept_vertices_, pose_bytes);
        s.box_range = whole(boxes->boxes, num_nodes_ * 24);
      } else if (shared && b != active[0]) {
        s.vertex_range = slot(active[0]).vertex_range;  // copied or uploaded once for the batch
        s.box_range = slot(active[0]).box_range;
      } else {
        if (resident) {
          s.vertices.reserve(pose_bytes);
          stream_.copy(*resident, shared ? 0 : b * pose_bytes, s.vertices, 0, pose_bytes);
          s.vertex_range = whole(s.vertices, pose_bytes);
        } else {
          upload_vertices(s, vertices.host.data() + b * num_vertices_ * 3);
        }
        s.box_range = whole(s.boxes, num_nodes_ * 24);
        refits.push_back({s.vertex_range, s.box_range});
      }
      stream_.upload(s.points, 0, points[b].data(), points[b].size_bytes());
      points_on_device_[b] = vk::DeviceRange(context_, s.points.handle(), 0, points[b].size_bytes());
    }
    std::vector<uint32_t> inverted(active.size(), 0);
    if (count_here) {  // counted in each pose's refit: every pose has its own
      inverted_counts_.reserve(inverted.size() * 4);
      stream_.upload(inverted_counts_, 0, inverted.data(), inverted.size() * 4);  // zeros
      for (size_t k = 0; k < active.size(); ++k) {
        const vk::BufferRange v = slot(active[k]).vertex_range;
        auto job = std::find_if(refits.begin(), refits.end(), [&](const RefitJob& j) {
          return j.vertices.buffer == v.buffer && j.vertices.offset == v.offset && j.count_slot < 0;
        });
        if (job == refits.end()) {  // a pose on shared vertices: a refit of its own to count
          refits.push_back({v, whole(slot(active[k]).boxes, num_nodes_ * 24), int32_t(k)});
        } else {
          job->count_slot = int32_t(k);
        }
      }
    }
    record_refit(refits, params.margin);
    if (count_here) stream_.download(inverted_counts_, 0, inverted.data(), inverted.size() * 4);
    record_query(count_, active, -params.epsilon);
    stream_.barrier();
    record_scan(active);
    stream_.barrier();
    for (const size_t b : active) {
      Slot& s = slot(b);
      stream_.download(s.offsets, 0, s.host_offsets.data(), (s.np + 1) * 4);
    }
    record_fill_prune(active, -params.epsilon, want);
    submit();
    if (keep) {  // the upload and the refit have run
      kept_host_.assign(vertices.host.begin(), vertices.host.end());
      boxes->valid = true;
    }

    std::vector<size_t> overflowed;
    for (const size_t b : active) {
      Slot& s = slot(b);
      const uint64_t total = s.host_offsets[s.np];
      if (total <= s.capacity) continue;
      check_binding("candidates", total * kEntryBytes);
      s.capacity = std::min<uint64_t>(max_binding_ / kEntryBytes, total + total / 4 + 64);
      reserve_entries(s);
      overflowed.push_back(b);
    }
    if (!overflowed.empty()) {
      // Submit 2: room for every entry, fill and prune again (the boxes and offsets stand).
      stream_.begin();
      for (Stage* st : {&fill_, &prune_}) st->sets.reset();
      record_fill_prune(overflowed, -params.epsilon, want);
      submit();
    }
    // The lists' entries, now that their number is known (the arrays have room for more):
    // one more submit, of copies alone.
    if (want.candidate_lists || want.parents) {
      stream_.begin();
      for (const size_t b : active) record_list_downloads(slot(b), want);
      submit();
    }
    for (size_t k = 0; k < active.size(); ++k) {
      const size_t b = active[k];
      collect(slot(b), want, results[b]);
      results[b].inverted_tets = count_here ? inverted[k] : host_count(b);
    }
  }

  // The slot's downloads as the run's answer: compacted parents, the candidates.
  static void collect(Slot& s, const PointInTetWant& want, PointInTetResult& r) {
    const uint64_t np = s.np, total = s.host_offsets[np];
    // Each point's candidates ascending by tet, as the CPU lists them. The shader sorts them,
    // but lavapipe (Mesa 22.3.6) leaves lists of hundreds out of order
    // (PointInTetConformance.LongCandidateListsMatchTheCpuOracle); on the host, per point.
    // (Parents keep the prune's order, the CPU's too.)
    auto ascending = [](uint32_t* tets, float* bary, uint32_t n) {
      for (uint32_t i = 1; i < n; ++i) {
        if (tets[i - 1] <= tets[i]) continue;
        std::vector<uint32_t> order(n);
        for (uint32_t k = 0; k < n; ++k) order[k] = k;
        std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return tets[a] < tets[b]; });
        std::vector<uint32_t> t(tets, tets + n);
        std::vector<float> l(bary, bary + 4 * size_t(n));
        for (uint32_t k = 0; k < n; ++k) {
          tets[k] = t[order[k]];
          std::copy_n(&l[4 * size_t(order[k])], 4, &bary[4 * size_t(k)]);
        }
        return;
      }
    };
    if (want.parents) {
      TetCandidates out;
      out.offsets.reserve(np + 1);
      out.offsets.push_back(0);
      for (uint64_t p = 0; p < np; ++p) {
        const uint32_t begin = s.host_offsets[p], kept = s.host_parent_counts[p];
        out.tets.insert(out.tets.end(), s.host_parent_tets.begin() + begin,
                        s.host_parent_tets.begin() + begin + kept);
        if (want.parent_barycentrics) {
          out.bary.insert(out.bary.end(), s.host_parent_bary.begin() + 4 * begin,
                          s.host_parent_bary.begin() + 4 * (begin + kept));
        }
        out.offsets.push_back(uint32_t(out.tets.size()));
      }
      r.parents = std::move(out);
    } else {
      r.parents = {};
    }
    r.candidates.offsets = s.host_offsets;
    if (want.candidate_lists) {
      s.host_cand_tets.resize(total);
      s.host_cand_bary.resize(4 * total);
      for (uint64_t p = 0; p < np; ++p) {
        const uint32_t begin = s.host_offsets[p];
        ascending(s.host_cand_tets.data() + begin, s.host_cand_bary.data() + 4 * size_t(begin),
                  s.host_offsets[p + 1] - begin);
      }
      r.candidates.tets = s.host_cand_tets;
      r.candidates.bary = s.host_cand_bary;
    } else {
      r.candidates.tets.clear();
      r.candidates.bary.clear();
    }
  }

  Slot& slot(size_t b) {
    while (slots_.size() <= b) slots_.push_back(std::make_unique<Slot>(context_));
    return *slots_[b];
  }

  void upload_vertices(Slot& s, const float* vertices) {
    const uint64_t bytes = std::max<uint64_t>(4, uint64_t(num_vertices_) * 12);
    s.vertices.reserve(bytes);
    stream_.upload(s.vertices, 0, vertices, uint64_t(num_vertices_) * 12);
    s.vertex_range = whole(s.vertices, bytes);
  }

  void check_binding(const char* what, uint64_t bytes) const {
    if (bytes > max_binding_) {
      throw Error("embed", ErrorKind::kUnsupported,
                  std::string("point-in-tet: the ") + what + " (" + std::to_string(bytes) +
                      " bytes) exceed the device's storage binding limit of " +
                      std::to_string(max_binding_) +
                      " bytes (maxStorageBufferRange); binding in chunks is not implemented");
    }
  }

  void reserve_pose(Slot& s, uint64_t np) {
    s.np = np;
    s.point_bytes = std::max<uint64_t>(4, np * 12);
    s.count_bytes = std::max<uint64_t>(4, np * 4);
    s.offset_bytes = (np + 1) * 4;
    s.block_bytes = std::max<uint64_t>(4, uint64_t(s.num_blocks) * 4);
    s.points.reserve(s.point_bytes);
    s.boxes.reserve(std::max<uint64_t>(4, num_nodes_ * 24));
    s.counts.reserve(s.count_bytes);
    s.offsets.reserve(s.offset_bytes);
    s.block_sums.reserve(s.block_bytes);
    s.parent_counts.reserve(s.count_bytes);
    s.near_entries = std::max<uint64_t>(1, np * kNear);
    s.near_tets.reserve(s.near_entries * 4);
    s.near_bary.reserve(s.near_entries * 16);
  }

  static void reserve_entries(Slot& s) {
    s.cand_tets.reserve(s.capacity * 4);
    s.cand_bary.reserve(s.capacity * 16);
    s.parent_tets.reserve(s.capacity * 4);
    s.parent_bary.reserve(s.capacity * 16);
  }

  static vk::BufferRange whole(const vk::StorageArray& a, uint64_t bytes) {
    return vk::BufferRange{a.handle(), 0, bytes};
  }

  // Dispatches `count` invocations from `begin` in as many dispatches as the device's
  // workgroup count allows; `set_range` writes (begin, count) of one dispatch into params.
  template <typename Params, typename SetRange>
  void dispatch_range(Stage& stage, VkDescriptorSet set, Params params, uint64_t begin,
                      uint64_t count, SetRange set_range) {
    const uint64_t wg = workgroup_size_;
    const uint64_t per_dispatch = uint64_t(context_.properties().max_workgroup_count_x) * wg;
    for (uint64_t b = 0; b < count; b += per_dispatch) {
      const uint64_t n = std::min(per_dispatch, count - b);
      set_range(params, uint32_t(begin + b), uint32_t(n));
      stream_.dispatch(stage.pipeline, set, &params, uint32_t(div_up(n, wg)));
    }
  }

  void record_refit(std::span<const RefitJob> jobs, float margin) {
    if (jobs.empty()) return;
    std::vector<VkDescriptorSet> sets;
    for (const RefitJob& job : jobs) {
      if (job.count_slot < 0) {
        const std::array<vk::BufferRange, 5> bindings = {whole(tets_, tets_bytes_), whole(leaf_tets_, leaf_bytes_),
                                                         whole(nodes_, nodes_bytes_), job.vertices, job.boxes};
        sets.push_back(refit_.sets.allocate(bindings));
        continue;
      }
      if (!refit_count_) {
        refit_count_ = std::make_unique<Stage>(context_, "point_in_tet_refit (count)", kPointInTetRefitCountSpv, 6,
                                               sizeof(PointInTetRefitParams), workgroup_size_, std::vector<uint32_t>{});
        refit_count_->sets.reset();
      }
      const std::array<vk::BufferRange, 6> bindings = {whole(tets_, tets_bytes_), whole(leaf_tets_, leaf_bytes_),
                                                       whole(nodes_, nodes_bytes_), job.vertices, job.boxes,
                                                       whole(inverted_counts_, inverted_counts_.capacity())};
      sets.push_back(refit_count_->sets.allocate(bindings));
    }
    for (size_t d = level_start_.size() - 1; d-- > 0;) {
      for (size_t k = 0; k < jobs.size(); ++k) {
        const VkDescriptorSet set = sets[k];
        Stage& stage = jobs[k].count_slot < 0 ? refit_ : *refit_count_;
        PointInTetRefitParams params{0, 0, margin, uint32_t(std::max(jobs[k].count_slot, 0))};
        dispatch_range(stage, set, params, level_start_[d], level_start_[d + 1] - level_start_[d],
                       [](PointInTetRefitParams& p, uint32_t b, uint32_t n) {
                         p.node_begin = b;
                         p.node_count = n;
                       });
      }
      stream_.barrier();  // the next level up reads these boxes; the query reads the root's
    }
  }

  void record_query(Stage& stage, std::span<const size_t> slots, float lowest) {
    for (const size_t b : slots) {
      const Slot& s = slot(b);
      const std::array<vk::BufferRange, 12> bindings = {
          whole(tets_, tets_bytes_),             whole(leaf_tets_, leaf_bytes_),
          whole(nodes_, nodes_bytes_),           s.vertex_range,
          s.box_range,                           whole(s.points, s.point_bytes),
          whole(s.counts, s.count_bytes),        whole(s.offsets, s.offset_bytes),
          whole(s.cand_tets, s.capacity * 4),    whole(s.cand_bary, s.capacity * 16),
          whole(s.near_tets, s.near_entries * 4), whole(s.near_bary, s.near_entries * 16)};
      const VkDescriptorSet set = stage.sets.allocate(bindings);
      const PointInTetQueryParams params{0, 0, lowest, uint32_t(s.capacity)};
      dispatch_range(stage, set, params, 0, s.np, [](PointInTetQueryParams& p, uint32_t b, uint32_t n) {
        p.point_begin = b;
        p.point_count = n;
      });
    }
  }

  void record_scan(std::span<const size_t> slots) {
    std::vector<VkDescriptorSet> sets;
    for (const size_t b : slots) {
      const Slot& s = slot(b);
      const std::array<vk::BufferRange, 3> bindings = {whole(s.counts, s.count_bytes),
                                                       whole(s.block_sums, s.block_bytes),
                                                       whole(s.offsets, s.offset_bytes)};
      sets.push_back(scan_.sets.allocate(bindings));
    }
    for (uint32_t phase = 0; phase < 3; ++phase) {
      for (size_t k = 0; k < slots.size(); ++k) {
        const Slot& s = slot(slots[k]);
        const PointInTetScanParams params{phase, uint32_t(s.np), s.num_blocks, 0};
        stream_.dispatch(scan_.pipeline, sets[k], &params, phase == 1 ? 1 : s.num_blocks);
      }
      if (phase < 2) stream_.barrier();
    }
  }

  // The downloads of a slot's lists: as many entries as its offsets say it found (the prune
  // leaves each point's parents at the start of its candidates' range).
  void record_list_downloads(Slot& s, const PointInTetWant& want) {
    const uint64_t total = s.host_offsets[s.np];
    auto download = [&](vk::StorageArray& from, auto& to, uint64_t count) {
      to.resize(count);
      if (count) stream_.download(from, 0, to.data(), count * 4);
    };
    if (want.candidate_lists) {
      download(s.cand_tets, s.host_cand_tets, total);
      download(s.cand_bary, s.host_cand_bary, 4 * total);
    }
    if (want.parents) {
      download(s.parent_counts, s.host_parent_counts, s.np);
      download(s.parent_tets, s.host_parent_tets, total);
      if (want.parent_barycentrics) download(s.parent_bary, s.host_parent_bary, 4 * total);
    }
  }

  // Fill (and prune) after the offsets are on the device.
  void record_fill_prune(std::span<const size_t> slots, float lowest, const PointInTetWant& want) {
    record_query(fill_, slots, lowest);
    if (!want.parents) return;
    stream_.barrier();
    for (const size_t b : slots) {
      Slot& s = slot(b);
      const std::array<vk::BufferRange, 7> bindings = {
          whole(tets_, tets_bytes_),            whole(s.offsets, s.offset_bytes),
          whole(s.cand_tets, s.capacity * 4),   whole(s.cand_bary, s.capacity * 16),
          whole(s.parent_tets, s.capacity * 4), whole(s.parent_bary, s.capacity * 16),
          whole(s.parent_counts, s.count_bytes)};
      const VkDescriptorSet set = prune_.sets.allocate(bindings);
      const PointInTetPruneParams params{0, 0, uint32_t(s.capacity), 0};
      dispatch_range(prune_, set, params, 0, s.np, [](PointInTetPruneParams& p, uint32_t b, uint32_t n) {
        p.point_begin = b;
        p.point_count = n;
      });
    }
  }

  void submit() {
    const uint32_t dispatches = stream_.dispatches();
    last_device_ms_ += std::max(stream_.submit_and_wait(), 0.0);
    stats_.dispatches += dispatches;
    ++stats_.submits;
  }

  vk::Context& context_;
  uint32_t workgroup_size_;
  uint32_t initial_capacity_;
  Stage refit_, count_, fill_, scan_, prune_;
  std::unique_ptr<Stage> refit_count_;  // the refit that counts inverted tets, made on the first count
  vk::CommandStream stream_;
  // Mesh: set once.
  vk::StorageArray tets_, leaf_tets_, nodes_;
  std::vector<std::unique_ptr<Slot>> slots_;  // per pose of the largest batch so far
  std::vector<vk::DeviceRange> points_on_device_;  // the last run's points, per pose (empty: none)
  // The last shared host vertices, their device copy and their boxes by margin (run_slots).
  struct KeptBoxes {
    float margin;
    bool valid;  // refit by a submit that completed
    vk::StorageArray boxes;
  };
  static constexpr size_t kMaxKeptMargins = 8;
  vk::StorageArray kept_vertices_, inverted_counts_;
  std::vector<float> kept_host_;
  std::vector<KeptBoxes> kept_boxes_;
  std::vector<uint32_t> level_start_;
  uint64_t num_nodes_ = 0;
  uint64_t tets_bytes_ = 4, leaf_bytes_ = 4, nodes_bytes_ = 4;
  uint64_t max_binding_ = 0;
  PointInTetVkStats stats_;
};

}  // namespace

std::unique_ptr<PointInTetKernel> make_point_in_tet_vk(const PointInTetVkOptions& options) {
  return std::make_unique<VkPointInTetKernel>(vk::Context::shared(), options);
}

std::unique_ptr<PointInTetKernel> make_point_in_tet_vk() {
  return make_point_in_tet_vk(PointInTetVkOptions{});
}

PointInTetVkStats point_in_tet_vk_stats(const PointInTetKernel& kernel) {
  const auto* vk_kernel = dynamic_cast<const VkPointInTetKernel*>(&kernel);
  return vk_kernel ? vk_kernel->stats() : PointInTetVkStats{};
}

std::vector<float> point_in_tet_vk_refit(PointInTetKernel& kernel, std::span<const float> vertices,
                                         float margin) {
  auto* vk_kernel = dynamic_cast<VkPointInTetKernel*>(&kernel);
  if (!vk_kernel) {
    throw Error("embed", ErrorKind::kUsage, "point_in_tet_vk_refit: not a Vulkan kernel");
  }
  return vk_kernel->refit_only(vertices, margin);
}

}  // namespace kdsm::kernels
