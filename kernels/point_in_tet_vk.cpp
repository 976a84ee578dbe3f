// Vulkan backend of the point-in-tet query (point_in_tet_vk.h): uploads, binds, dispatches,
// reads back. The arithmetic lives in compute_shaders/point_in_tet_*.comp and mirrors
// point_in_tet.cpp / point_in_tet_cpu.cpp operation for operation.
//
// Where each step runs, and why:
//   refit   device, one dispatch per level in the one command buffer;
//   count   device; the prefix sum of the counts on the device too (three dispatches), so
//           the host need not read the counts back between count and fill;
//   fill    device, each point inserting its hits in tet order (the CPU sorts them after);
//   prune   device, one invocation per point (lists are a handful of tets);
//   host    sizes the candidate arrays before the total is known (grown and filled again
//           in a second submit when a run does not fit), compacts the pruned ranges.
// Arrays are bound whole: sizes past maxStorageBufferRange (or max_binding_bytes) throw
// kUnsupported rather than being chunked (the sample needs a few MiB).
#include "point_in_tet_vk.h"

#include <algorithm>
#include <array>
#include <string>

#include "error.h"
#include "point_in_tet_prune_spv.h"
#include "point_in_tet_query_spv.h"
#include "point_in_tet_refit_spv.h"
#include "point_in_tet_scan_spv.h"
#include "vk/buffer.h"
#include "vk/command_stream.h"
#include "vk/context.h"
#include "vk/pipeline.h"

namespace kdsm::kernels {
namespace {

uint64_t div_up(uint64_t a, uint64_t b) { return (a + b - 1) / b; }

constexpr uint32_t kScanItems = 8;     // counts per invocation (constant_id 2 of the scan)
constexpr uint32_t kMaxBvhDepth = 62;  // the shaders' traversal stack holds 64 nodes
constexpr uint64_t kEntryBytes = 16;   // the widest per-entry array: 4 barycentrics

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

class VkPointInTetKernel final : public PointInTetKernel {
 public:
  VkPointInTetKernel(vk::Context& context, const PointInTetVkOptions& options)
      : context_(context),
        workgroup_size_(options.workgroup_size ? options.workgroup_size
                                               : vk::default_workgroup_size(context)),
        initial_capacity_(options.initial_capacity),
        refit_(context, "point_in_tet_refit", kPointInTetRefitSpv, 5, sizeof(PointInTetRefitParams),
               workgroup_size_, {}),
        count_(context, "point_in_tet_query (count)", kPointInTetQuerySpv, 10,
               sizeof(PointInTetQueryParams), workgroup_size_, {0}),
        fill_(context, "point_in_tet_query (fill)", kPointInTetQuerySpv, 10,
              sizeof(PointInTetQueryParams), workgroup_size_, {1}),
        scan_(context, "point_in_tet_scan", kPointInTetScanSpv, 3, sizeof(PointInTetScanParams),
              workgroup_size_, {kScanItems}),
        prune_(context, "point_in_tet_prune", kPointInTetPruneSpv, 7, sizeof(PointInTetPruneParams),
               workgroup_size_, {}),
        stream_(context),
        tets_(context),
        leaf_tets_(context),
        nodes_(context),
        vertices_(context),
        points_(context),
        boxes_(context),
        counts_(context),
        block_sums_(context),
        offsets_(context),
        cand_tets_(context),
        cand_bary_(context),
        parent_tets_(context),
        parent_bary_(context),
        parent_counts_(context) {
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
    reserve_pose(vertices.size_bytes(), 0);
    stream_.begin();
    refit_.sets.reset();
    stream_.upload(vertices_, 0, vertices.data(), vertices.size_bytes());
    record_refit(margin);
    stream_.download(boxes_, 0, boxes.data(), boxes.size() * sizeof(float));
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
    num_nodes_ = bvh.num_nodes();
    tets_bytes_ = std::max<uint64_t>(4, tets.size_bytes());
    leaf_bytes_ = std::max<uint64_t>(4, bvh.leaf_tets.size() * 4);
    nodes_bytes_ = std::max<uint64_t>(4, nodes.size() * 4);
    tets_.reserve(tets_bytes_);
    leaf_tets_.reserve(leaf_bytes_);
    nodes_.reserve(nodes_bytes_);
    boxes_.reserve(std::max<uint64_t>(4, num_nodes_ * 24));
    stream_.begin();
    stream_.upload(tets_, 0, tets.data(), tets.size_bytes());
    stream_.upload(leaf_tets_, 0, bvh.leaf_tets.data(), bvh.leaf_tets.size() * 4);
    stream_.upload(nodes_, 0, nodes.data(), nodes.size() * 4);
    stream_.submit_and_wait();
  }

  void do_run(std::span<const float> vertices, std::span<const float> points,
              const PointInTetParams& params, TetCandidates* candidates,
              TetCandidates* parents) override {
    const vk::StreamTally tallied(stream_, tally_);
    const uint64_t np = points.size() / 3;
    stats_ = {};
    last_device_ms_ = 0.0;
    if (np == 0 || num_tets_ == 0) {  // nothing to find: every list empty
      for (TetCandidates* out : {candidates, parents}) {
        if (out) *out = TetCandidates{std::vector<uint32_t>(np + 1, 0), {}, {}};
      }
      return;
    }
    const uint64_t wg = workgroup_size_;
    num_blocks_ = uint32_t(div_up(np, wg * kScanItems));
    if (num_blocks_ > context_.properties().max_workgroup_count_x || np >= UINT32_MAX) {
      throw Error("embed", ErrorKind::kUnsupported,
                  "point-in-tet: " + std::to_string(np) +
                      " points exceed the device scan's "
                      "workgroup count limit");
    }
    check_binding("vertices", vertices.size_bytes());
    check_binding("points", points.size_bytes());
    if (capacity_ == 0) {
      const uint64_t max_entries = max_binding_ / kEntryBytes;
      capacity_ = std::min<uint64_t>(
          max_entries, std::max<uint64_t>(1, initial_capacity_ ? initial_capacity_ : 4 * np));
    }
    reserve_pose(vertices.size_bytes(), np);
    reserve_entries();

    // Submit 1: everything; normally the only one.
    host_offsets_.assign(np + 1, 0);
    stream_.begin();
    for (Stage* s : {&refit_, &count_, &fill_, &scan_, &prune_}) s->sets.reset();
    stream_.upload(vertices_, 0, vertices.data(), vertices.size_bytes());
    stream_.upload(points_, 0, points.data(), points.size_bytes());
    record_refit(params.margin);
    record_query(count_, np, -params.epsilon);
    stream_.barrier();
    record_scan(np);
    stream_.barrier();
    stream_.download(offsets_, 0, host_offsets_.data(), (np + 1) * 4);
    record_fill_prune(np, -params.epsilon, candidates != nullptr, parents != nullptr);
    submit();

    const uint64_t total = host_offsets_[np];
    if (total > capacity_) {
      // Submit 2: room for every entry, fill and prune again (the boxes and offsets stand).
      check_binding("candidates", total * kEntryBytes);
      capacity_ = std::min<uint64_t>(max_binding_ / kEntryBytes, total + total / 4 + 64);
      reserve_entries();
      stream_.begin();
      for (Stage* s : {&fill_, &prune_}) s->sets.reset();
      record_fill_prune(np, -params.epsilon, candidates != nullptr, parents != nullptr);
      submit();
    }

    if (parents) {
      TetCandidates out;
      out.offsets.reserve(np + 1);
      out.offsets.push_back(0);
      for (uint64_t p = 0; p < np; ++p) {
        const uint32_t begin = host_offsets_[p], kept = host_parent_counts_[p];
        out.tets.insert(out.tets.end(), host_parent_tets_.begin() + begin,
                        host_parent_tets_.begin() + begin + kept);
        out.bary.insert(out.bary.end(), host_parent_bary_.begin() + 4 * begin,
                        host_parent_bary_.begin() + 4 * (begin + kept));
        out.offsets.push_back(uint32_t(out.tets.size()));
      }
      *parents = std::move(out);
    }
    if (candidates) {
      host_cand_tets_.resize(total);
      host_cand_bary_.resize(4 * total);
      candidates->offsets = host_offsets_;
      candidates->tets = host_cand_tets_;
      candidates->bary = host_cand_bary_;
    }
  }

 private:
  void check_binding(const char* what, uint64_t bytes) const {
    if (bytes > max_binding_) {
      throw Error("embed", ErrorKind::kUnsupported,
                  std::string("point-in-tet: the ") + what + " (" + std::to_string(bytes) +
                      " bytes) exceed the device's storage binding limit of " +
                      std::to_string(max_binding_) +
                      " bytes (maxStorageBufferRange); binding in chunks is not implemented");
    }
  }

  void reserve_pose(uint64_t vertex_bytes, uint64_t np) {
    vertex_bytes_ = std::max<uint64_t>(4, vertex_bytes);
    point_bytes_ = std::max<uint64_t>(4, np * 12);
    count_bytes_ = std::max<uint64_t>(4, np * 4);
    offset_bytes_ = (np + 1) * 4;
    block_bytes_ = std::max<uint64_t>(4, uint64_t(num_blocks_) * 4);
    vertices_.reserve(vertex_bytes_);
    points_.reserve(point_bytes_);
    counts_.reserve(count_bytes_);
    offsets_.reserve(offset_bytes_);
    block_sums_.reserve(block_bytes_);
    parent_counts_.reserve(count_bytes_);
  }

  void reserve_entries() {
    cand_tets_.reserve(capacity_ * 4);
    cand_bary_.reserve(capacity_ * 16);
    parent_tets_.reserve(capacity_ * 4);
    parent_bary_.reserve(capacity_ * 16);
  }

  vk::BufferRange whole(const vk::StorageArray& a, uint64_t bytes) const {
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

  void record_refit(float margin) {
    const std::array<vk::BufferRange, 5> bindings = {
        whole(tets_, tets_bytes_), whole(leaf_tets_, leaf_bytes_), whole(nodes_, nodes_bytes_),
        whole(vertices_, vertex_bytes_), whole(boxes_, num_nodes_ * 24)};
    const VkDescriptorSet set = refit_.sets.allocate(bindings);
    for (size_t d = level_start_.size() - 1; d-- > 0;) {
      PointInTetRefitParams params{0, 0, margin, 0};
      dispatch_range(refit_, set, params, level_start_[d], level_start_[d + 1] - level_start_[d],
                     [](PointInTetRefitParams& p, uint32_t b, uint32_t n) {
                       p.node_begin = b;
                       p.node_count = n;
                     });
      stream_.barrier();  // the next level up reads these boxes; the query reads the root's
    }
  }

  void record_query(Stage& stage, uint64_t np, float lowest) {
    const std::array<vk::BufferRange, 10> bindings = {
        whole(tets_, tets_bytes_),        whole(leaf_tets_, leaf_bytes_),
        whole(nodes_, nodes_bytes_),      whole(vertices_, vertex_bytes_),
        whole(boxes_, num_nodes_ * 24),   whole(points_, point_bytes_),
        whole(counts_, count_bytes_),     whole(offsets_, offset_bytes_),
        whole(cand_tets_, capacity_ * 4), whole(cand_bary_, capacity_ * 16)};
    const VkDescriptorSet set = stage.sets.allocate(bindings);
    const PointInTetQueryParams params{0, 0, lowest, uint32_t(capacity_)};
    dispatch_range(stage, set, params, 0, np, [](PointInTetQueryParams& p, uint32_t b, uint32_t n) {
      p.point_begin = b;
      p.point_count = n;
    });
  }

  void record_scan(uint64_t np) {
    const std::array<vk::BufferRange, 3> bindings = {whole(counts_, count_bytes_),
                                                     whole(block_sums_, block_bytes_),
                                                     whole(offsets_, offset_bytes_)};
    const VkDescriptorSet set = scan_.sets.allocate(bindings);
    for (uint32_t phase = 0; phase < 3; ++phase) {
      const PointInTetScanParams params{phase, uint32_t(np), num_blocks_, 0};
      stream_.dispatch(scan_.pipeline, set, &params, phase == 1 ? 1 : num_blocks_);
      if (phase < 2) stream_.barrier();
    }
  }

  // Fill (and prune) after the offsets are on the device, with the downloads they feed.
  void record_fill_prune(uint64_t np, float lowest, bool want_candidates, bool want_parents) {
    record_query(fill_, np, lowest);
    if (want_candidates) {
      host_cand_tets_.resize(capacity_);
      host_cand_bary_.resize(4 * capacity_);
      stream_.download(cand_tets_, 0, host_cand_tets_.data(), capacity_ * 4);
      stream_.download(cand_bary_, 0, host_cand_bary_.data(), capacity_ * 16);
    }
    if (!want_parents) return;
    stream_.barrier();
    const std::array<vk::BufferRange, 7> bindings = {
        whole(tets_, tets_bytes_),          whole(offsets_, offset_bytes_),
        whole(cand_tets_, capacity_ * 4),   whole(cand_bary_, capacity_ * 16),
        whole(parent_tets_, capacity_ * 4), whole(parent_bary_, capacity_ * 16),
        whole(parent_counts_, count_bytes_)};
    const VkDescriptorSet set = prune_.sets.allocate(bindings);
    const PointInTetPruneParams params{0, 0, uint32_t(capacity_), 0};
    dispatch_range(prune_, set, params, 0, np,
                   [](PointInTetPruneParams& p, uint32_t b, uint32_t n) {
                     p.point_begin = b;
                     p.point_count = n;
                   });
    host_parent_counts_.resize(np);
    host_parent_tets_.resize(capacity_);
    host_parent_bary_.resize(4 * capacity_);
    stream_.download(parent_counts_, 0, host_parent_counts_.data(), np * 4);
    stream_.download(parent_tets_, 0, host_parent_tets_.data(), capacity_ * 4);
    stream_.download(parent_bary_, 0, host_parent_bary_.data(), capacity_ * 16);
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
  vk::CommandStream stream_;
  // Mesh: set once.
  vk::StorageArray tets_, leaf_tets_, nodes_;
  // Per run.
  vk::StorageArray vertices_, points_, boxes_, counts_, block_sums_, offsets_;
  vk::StorageArray cand_tets_, cand_bary_, parent_tets_, parent_bary_, parent_counts_;
  std::vector<uint32_t> level_start_;
  uint64_t num_nodes_ = 0;
  uint64_t tets_bytes_ = 4, leaf_bytes_ = 4, nodes_bytes_ = 4;
  uint64_t vertex_bytes_ = 4, point_bytes_ = 4, count_bytes_ = 4, offset_bytes_ = 4,
           block_bytes_ = 4;
  uint32_t num_blocks_ = 0;
  uint64_t capacity_ = 0;  // candidate entries the arrays hold (grows, never shrinks)
  uint64_t max_binding_ = 0;
  // Download targets (sized before recording: the copies land there after the wait).
  std::vector<uint32_t> host_offsets_, host_cand_tets_, host_parent_tets_, host_parent_counts_;
  std::vector<float> host_cand_bary_, host_parent_bary_;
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
