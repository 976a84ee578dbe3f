// Vulkan backend of the Poisson morph's Jacobi solve (poisson_jacobi_vk.h): uploads, binds,
// dispatches, reads back. The arithmetic lives in compute_shaders/poisson_jacobi.comp and
// mirrors jacobi_cpu (poisson_jacobi_cpu.cpp) operation for operation.
//
// Several checks per submit: each check sweep reduces its largest change on the device and
// a one-invocation decide pass (compute_shaders/poisson_jacobi_decide.comp) applies the
// stop rule there, so a submit holds several checks (their sweeps, barriers and decisions:
// 1, 2, 4, … up to checks_per_submit) and the host waits once per submit, not per check. Once a decision has
// stopped the run, the sweeps recorded after it return at once: the CPU's sweep count
// exactly, no sweep runs past the one that converged. The host reads the 16-byte state
// after each submit; the final iterate — in the buffer the last real sweep wrote, known
// only then — comes back in one more submit: a gather pass packs the free vertices' values
// into the other iterate, and only those come back (the host holds the fixed ones).
#include "kernels/poisson_jacobi_vk.h"

#include <algorithm>
#include <array>
#include <bit>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "base/error.h"
#include "kernels/vk/buffer.h"
#include "kernels/vk/command_stream.h"
#include "kernels/vk/context.h"
#include "kernels/vk/pipeline.h"
#include "poisson_jacobi_decide_spv.h"
#include "poisson_jacobi_spv.h"

namespace kdsm::kernels {
namespace {

uint64_t div_up(uint64_t a, uint64_t b) { return (a + b - 1) / b; }

// The vertices of a mask the sweeps visit (free: entry 0), and those they read (the free
// ones and their neighbours), each ascending.
struct Lists {
  std::vector<uint32_t> free, needed;
};

Lists lists_of(std::span<const uint8_t> mask, std::span<const uint32_t> offsets, std::span<const uint32_t> neighbours) {
  Lists out;
  std::vector<uint8_t> read(mask.size(), 0);
  for (size_t v = 0; v < mask.size(); ++v) {
    if (mask[v] != 0) continue;
    out.free.push_back(uint32_t(v));
    read[v] = 1;
    for (uint32_t k = offsets[v]; k < offsets[v + 1]; ++k) read[neighbours[k]] = 1;
  }
  for (size_t v = 0; v < read.size(); ++v) {
    if (read[v]) out.needed.push_back(uint32_t(v));
  }
  return out;
}

// The scatter pass's buffer: the needed vertices, then their values in x (as float bits).
std::vector<uint32_t> needed_values(std::span<const uint32_t> needed, std::span<const float> x) {
  const size_t n = needed.size();
  std::vector<uint32_t> out(4 * n);
  std::copy(needed.begin(), needed.end(), out.begin());
  for (size_t i = 0; i < n; ++i) {
    for (size_t c = 0; c < 3; ++c) out[n + 3 * i + c] = std::bit_cast<uint32_t>(x[3 * size_t(needed[i]) + c]);
  }
  return out;
}

// The workgroup size, once the device is known to run the shader: its subgroupMax needs
// subgroup arithmetic in compute shaders.
uint32_t checked_workgroup_size(vk::Context& context, const PoissonJacobiVkOptions& options) {
  VkPhysicalDeviceSubgroupProperties subgroup{
      VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  VkPhysicalDeviceProperties2 properties{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  properties.pNext = &subgroup;
  vkGetPhysicalDeviceProperties2(context.physical(), &properties);
  if (!(subgroup.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) ||
      !(subgroup.supportedOperations & VK_SUBGROUP_FEATURE_ARITHMETIC_BIT)) {
    throw Error("morph", ErrorKind::kUnsupported,
                "Jacobi: the Vulkan device " + context.properties().name +
                    " has no subgroup arithmetic in compute shaders");
  }
  return options.workgroup_size ? options.workgroup_size : vk::default_workgroup_size(context);
}

class VkPoissonJacobiKernel final : public PoissonJacobiKernel {
 public:
  VkPoissonJacobiKernel(vk::Context& context, const PoissonJacobiVkOptions& options)
      : context_(context),
        workgroup_size_(checked_workgroup_size(context, options)),
        checks_per_submit_(std::max<uint32_t>(1, options.checks_per_submit)),
        pipeline_(context, vk::PipelineSpec{"poisson_jacobi", kPoissonJacobiSpv, 8, 0,
                                            sizeof(PoissonJacobiSweepParams), workgroup_size_, {}}),
        decide_(context, vk::PipelineSpec{"poisson_jacobi_decide", kPoissonJacobiDecideSpv, 1, 0,
                                          sizeof(PoissonJacobiDecideParams), workgroup_size_, {}}),
        sets_(context, pipeline_),
        decide_sets_(context, decide_),
        stream_(context),
        offsets_(context),
        neighbours_(context),
        weights_(context),
        free_(context),
        needed_(context),
        iterate_{vk::StorageArray(context), vk::StorageArray(context)},
        change_(context),
        batch_sets_(context, pipeline_),
        batch_decide_sets_(context, decide_) {}

  std::string_view backend_name() const override { return "vulkan"; }
  PoissonJacobiVkStats stats() const { return stats_; }

  void fill_iterates(float value) {
    if (num_vertices() == 0) return;
    const std::vector<float> fill(3 * num_vertices(), value);
    stream_.begin();
    for (vk::StorageArray& it : iterate_) stream_.upload(it, 0, fill.data(), iterate_bytes_);
    stream_.submit_and_wait();
  }

 protected:
  void do_set_system(const PoissonJacobiSystem& s) override {
    const vk::StreamTally tallied(stream_, tally_);
    const uint64_t nv = s.num_vertices();
    const uint64_t ne = s.neighbours.size();
    offsets_bytes_ = (nv + 1) * 4;
    entry_bytes_ = std::max<uint64_t>(4, ne * 4);
    free_bytes_ = std::max<uint64_t>(4, nv * 4);     // room for a list of every vertex
    needed_bytes_ = std::max<uint64_t>(4, nv * 16);  // and for every vertex's value
    iterate_bytes_ = std::max<uint64_t>(4, nv * 12);
    check_binding("offsets", offsets_bytes_);
    check_binding("neighbours", entry_bytes_);
    check_binding("iterates", iterate_bytes_);
    check_binding("needed values", needed_bytes_);
    sets_.reset();
    offsets_.reserve(offsets_bytes_);
    neighbours_.reserve(entry_bytes_);
    weights_.reserve(entry_bytes_);
    free_.reserve(free_bytes_);
    needed_.reserve(needed_bytes_);
    for (vk::StorageArray& it : iterate_) it.reserve(iterate_bytes_);
    change_.reserve(32);
    // Set p reads iterate p and writes the other.
    for (int p = 0; p < 2; ++p) {
      const std::array<vk::BufferRange, 8> bindings = {
          whole(offsets_, offsets_bytes_),       whole(neighbours_, entry_bytes_),
          whole(weights_, entry_bytes_),         whole(free_, free_bytes_),
          whole(iterate_[p], iterate_bytes_),    whole(iterate_[1 - p], iterate_bytes_),
          whole(change_, 32),                    whole(needed_, needed_bytes_)};
      sets_for_[p] = sets_.allocate(bindings);
    }
    decide_sets_.reset();
    const std::array<vk::BufferRange, 1> state = {whole(change_, 32)};
    decide_set_ = decide_sets_.allocate(state);
    pending_.reset();
    host_offsets_ = s.offsets;
    host_neighbours_ = s.neighbours;
    lists_ = lists_of(s.fixed, host_offsets_, host_neighbours_);
    const std::vector<uint32_t>& list = lists_.free;
    stream_.begin();
    stream_.upload(offsets_, 0, s.offsets.data(), s.offsets.size() * 4);
    stream_.upload(neighbours_, 0, s.neighbours.data(), ne * 4);
    stream_.upload(weights_, 0, s.weights.data(), ne * 4);
    if (!list.empty()) stream_.upload(free_, 0, list.data(), list.size() * 4);
    stream_.submit_and_wait();
  }

  // The free list goes up with the next run's first submit (one submit less per solve).
  void do_set_fixed(std::span<const uint8_t> mask) override {
    pending_ = lists_of(mask, host_offsets_, host_neighbours_);
  }

  PoissonJacobiReport do_run(std::span<float> x, const PoissonJacobiParams& params) override {
    const vk::StreamTally tallied(stream_, tally_);
    stats_ = {};
    const uint64_t nv = num_vertices();
    if (nv == 0) return jacobi_cpu(PoissonJacobiSystem{}, x, params);  // no vertices, no device work
    if (params.max_sweeps == 0) return {};

    const PoissonJacobiSweepParams sweep{0, 0, params.omega, 1 - params.omega, 0, 0};
    // The run's state on the device (poisson_jacobi_decide.comp): change bits, stopped,
    // sweeps at the last check, its change bits, the sweeps' indirect workgroup counts.
    std::array<uint32_t, 4> state = {0, 0, 0, 0};
    int current = 0;        // the iterate buffer the next recorded sweep reads
    uint32_t recorded = 0;  // sweeps recorded so far
    stream_.begin();
    if (pending_) {
      lists_ = std::move(*pending_);
      pending_.reset();
      if (!lists_.free.empty()) stream_.upload(free_, 0, lists_.free.data(), lists_.free.size() * 4);
    }
    const uint32_t groups = uint32_t(div_up(lists_.free.size(), workgroup_size_));
    const std::array<uint32_t, 8> start = {0, 0, 0, 0, groups, 1, 1, 0};
    stream_.upload(change_, 0, start.data(), sizeof start);  // before the scatter binds it
    upload_needed(needed_, lists_.needed, x, sets_for_);
    stream_.barrier();
    // Checks per submit: 1, 2, 4, … up to checks_per_submit_, so a solve that converges at
    // its first checks (the hybrid's later rounds start near their solution) records few
    // sweeps past them, and a long one waits once per checks_per_submit_ checks.
    for (uint32_t budget = 1; recorded < params.max_sweeps && state[1] == 0;
         budget = std::min(2 * budget, checks_per_submit_)) {
      if (recorded > 0) stream_.begin();
      bool first = true;  // the submit's first sweep needs no barrier before it
      for (uint32_t checks = 0; checks < budget && recorded < params.max_sweeps;) {
        // Sweeps up to the next check sweep, or to max_sweeps if that comes first.
        const uint64_t next_check = (uint64_t(recorded) / params.check_every + 1) * params.check_every;
        const auto end = uint32_t(std::min<uint64_t>(next_check, params.max_sweeps));
        const bool check = end == next_check;
        for (uint32_t s = recorded; s < end; ++s) {
          if (!first) stream_.barrier();  // this sweep reads the last one's output (and the stop flag)
          first = false;
          PoissonJacobiSweepParams p = sweep;
          p.check = check && s + 1 == end;
          record_sweep(sets_for_[current], change_, p, lists_.free.size());
          current = 1 - current;
        }
        recorded = end;
        if (check) {
          stream_.barrier();
          const PoissonJacobiDecideParams decide{end, params.tolerance};
          stream_.dispatch(decide_, decide_set_, &decide, 1);
          ++checks;
        }
      }
      stream_.download(change_, 0, state.data(), sizeof state);
      submit();
    }
    PoissonJacobiReport report;
    report.converged = state[1] != 0;
    report.sweeps = report.converged ? state[2] : params.max_sweeps;
    report.last_change = std::bit_cast<float>(state[3]);
    // After n sweeps from iterate 0 the latest is iterate n mod 2 (stopped sweeps write nothing).
    const int latest = int(report.sweeps % 2);
    read_free(sets_for_[latest], iterate_[1 - latest], lists_.free, x);
    return report;
  }

  // The fields side by side, as do_run does one: each sweep recorded for every running
  // field, then one barrier; each check followed by their decide passes; one wait a submit
  // for the batch, until every field has stopped or the sweep cap. Within a submit a field
  // that stops sweeps no further (empty indirect dispatches); after the submit it is no
  // longer recorded. Each field's iterates and sweep count are do_run's.
  std::vector<PoissonJacobiReport> do_run_batch(std::span<const std::span<const uint8_t>> masks,
                                         std::span<const std::span<float>> xs, const PoissonJacobiParams& params) override {
    const vk::StreamTally tallied(stream_, tally_);
    stats_ = {};
    const uint64_t nv = num_vertices();
    const size_t count = xs.size();
    std::vector<PoissonJacobiReport> reports(count);
    if (nv == 0 || params.max_sweeps == 0) {
      for (size_t b = 0; b < count; ++b) {
        if (nv == 0) reports[b] = jacobi_cpu(PoissonJacobiSystem{}, xs[b], params);
      }
      return reports;
    }
    const PoissonJacobiSweepParams sweep{0, 0, params.omega, 1 - params.omega, 0, 0};
    batch_sets_.reset();
    batch_decide_sets_.reset();
    stream_.begin();
    for (size_t b = 0; b < count; ++b) {
      Field& f = field(b);
      f.free.reserve(free_bytes_);
      f.needed.reserve(needed_bytes_);
      for (vk::StorageArray& it : f.iterate) it.reserve(iterate_bytes_);
      f.change.reserve(32);
      for (int p = 0; p < 2; ++p) {
        const std::array<vk::BufferRange, 8> bindings = {
            whole(offsets_, offsets_bytes_),      whole(neighbours_, entry_bytes_),
            whole(weights_, entry_bytes_),        whole(f.free, free_bytes_),
            whole(f.iterate[p], iterate_bytes_),  whole(f.iterate[1 - p], iterate_bytes_),
            whole(f.change, 32),                  whole(f.needed, needed_bytes_)};
        f.sets_for[p] = batch_sets_.allocate(bindings);
      }
      const std::array<vk::BufferRange, 1> state = {whole(f.change, 32)};
      f.decide_set = batch_decide_sets_.allocate(state);
      Lists lists = lists_of(masks[b], host_offsets_, host_neighbours_);
      f.list = std::move(lists.free);
      f.state = {0, 0, 0, 0};
      const std::array<uint32_t, 8> start = {0, 0, 0, 0, uint32_t(div_up(f.list.size(), workgroup_size_)), 1, 1, 0};
      if (!f.list.empty()) stream_.upload(f.free, 0, f.list.data(), f.list.size() * 4);
      stream_.upload(f.change, 0, start.data(), sizeof start);  // before the scatter binds it
      upload_needed(f.needed, lists.needed, xs[b], f.sets_for);
    }
    stream_.barrier();
    // The fields still running as of the last submit's read-back: a stopped field's sweeps
    // would be empty dispatches, so they are no longer recorded.
    std::vector<Field*> live;
    for (size_t b = 0; b < count; ++b) live.push_back(fields_[b].get());
    int current = 0;
    uint32_t recorded = 0;
    for (uint32_t budget = 1; recorded < params.max_sweeps && !live.empty();
         budget = std::min(2 * budget, checks_per_submit_)) {
      if (recorded > 0) stream_.begin();
      bool first = true;
      for (uint32_t checks = 0; checks < budget && recorded < params.max_sweeps;) {
        const uint64_t next_check = (uint64_t(recorded) / params.check_every + 1) * params.check_every;
        const auto end = uint32_t(std::min<uint64_t>(next_check, params.max_sweeps));
        const bool check = end == next_check;
        for (uint32_t s = recorded; s < end; ++s) {
          if (!first) stream_.barrier();
          first = false;
          PoissonJacobiSweepParams p = sweep;
          p.check = check && s + 1 == end;
          for (Field* f : live) record_sweep(f->sets_for[current], f->change, p, f->list.size());
          current = 1 - current;
        }
        recorded = end;
        if (check) {
          stream_.barrier();
          const PoissonJacobiDecideParams decide{end, params.tolerance};
          for (Field* f : live) stream_.dispatch(decide_, f->decide_set, &decide, 1);
          ++checks;
        }
      }
      for (Field* f : live) stream_.download(f->change, 0, f->state.data(), sizeof f->state);
      submit();
      std::erase_if(live, [](const Field* f) { return f->state[1] != 0; });
    }
    stream_.begin();
    std::vector<std::vector<float>> packed(count);
    for (size_t b = 0; b < count; ++b) {
      Field& f = *fields_[b];
      PoissonJacobiReport& r = reports[b];
      r.converged = f.state[1] != 0;
      r.sweeps = r.converged ? f.state[2] : params.max_sweeps;
      r.last_change = std::bit_cast<float>(f.state[3]);
      const int latest = int(r.sweeps % 2);
      record_gather(f.sets_for[latest], f.list.size());
      packed[b].resize(3 * f.list.size());
    }
    stream_.barrier();
    for (size_t b = 0; b < count; ++b) {
      Field& f = *fields_[b];
      if (f.list.empty()) continue;
      stream_.download(f.iterate[1 - reports[b].sweeps % 2], 0, packed[b].data(), packed[b].size() * 4);
    }
    submit();
    for (size_t b = 0; b < count; ++b) scatter(fields_[b]->list, packed[b], xs[b]);
    return reports;
  }

 private:
  void check_binding(const char* what, uint64_t bytes) const {
    const uint64_t limit = context_.properties().max_storage_buffer_range;
    if (bytes > limit) {
      throw Error("morph", ErrorKind::kUnsupported,
                  std::string("Jacobi: the ") + what + " (" + std::to_string(bytes) +
                      " bytes) exceed the device's storage binding limit of " +
                      std::to_string(limit) + " bytes (maxStorageBufferRange)");
    }
  }

  static vk::BufferRange whole(const vk::StorageArray& a, uint64_t bytes) {
    return vk::BufferRange{a.handle(), 0, bytes};
  }

  // One sweep of a field's `count` free vertices through `set` (its iterates, read and
  // written; `state` holds its stop flag and indirect counts): one dispatch of the state's
  // indirect count (none once stopped), or as many direct dispatches as the workgroup count
  // limit needs (independent ranges of the list, no barrier between them; the shader's stop
  // check skips them).
  void record_sweep(VkDescriptorSet set, const vk::StorageArray& state, PoissonJacobiSweepParams params,
                    uint64_t count) {
    const uint64_t wg = workgroup_size_;
    const uint64_t per_dispatch = uint64_t(context_.properties().max_workgroup_count_x) * wg;
    if (count <= per_dispatch) {
      params.vertex_begin = 0;
      params.vertex_count = uint32_t(count);
      stream_.dispatch_indirect(pipeline_, set, &params, state, 16);
      return;
    }
    for (uint64_t b = 0; b < count; b += per_dispatch) {
      const uint64_t n = std::min(per_dispatch, count - b);
      params.vertex_begin = uint32_t(b);
      params.vertex_count = uint32_t(n);
      stream_.dispatch(pipeline_, set, &params, uint32_t(div_up(n, wg)));
    }
  }

  // The gather pass through `set` (reading the latest iterate): the `count` free vertices'
  // values packed at the start of the other iterate.
  void record_gather(VkDescriptorSet set, uint64_t count) {
    const uint64_t wg = workgroup_size_;
    const uint64_t per_dispatch = uint64_t(context_.properties().max_workgroup_count_x) * wg;
    for (uint64_t b = 0; b < count; b += per_dispatch) {
      const uint64_t n = std::min(per_dispatch, count - b);
      const PoissonJacobiSweepParams params{uint32_t(b), uint32_t(n), 0.0f, 0.0f, 0, 2};
      stream_.dispatch(pipeline_, set, &params, uint32_t(div_up(n, wg)));
    }
  }

  // The packed values (3 a free vertex) into x at their vertices.
  static void scatter(std::span<const uint32_t> list, std::span<const float> packed, std::span<float> x) {
    for (size_t i = 0; i < list.size(); ++i) std::copy_n(&packed[3 * i], 3, &x[3 * size_t(list[i])]);
  }

  // One more submit: the free values of the latest iterate (read through `set`) packed into
  // `other`, read back and scattered into x.
  void read_free(VkDescriptorSet set, vk::StorageArray& other, std::span<const uint32_t> list, std::span<float> x) {
    std::vector<float> packed(3 * list.size());
    stream_.begin();
    record_gather(set, list.size());
    stream_.barrier();
    if (!list.empty()) stream_.download(other, 0, packed.data(), packed.size() * 4);
    submit();
    scatter(list, packed, x);
  }

  // What the run reads of x (`needed`, with their values) into `array`, and the scatter pass
  // through both sets, so each iterate holds them.
  void upload_needed(vk::StorageArray& array, std::span<const uint32_t> needed, std::span<const float> x,
                     const std::array<VkDescriptorSet, 2>& sets) {
    if (needed.empty()) return;
    const std::vector<uint32_t> data = needed_values(needed, x);
    stream_.upload(array, 0, data.data(), data.size() * 4);
    const uint64_t n = needed.size(), wg = workgroup_size_;
    const uint64_t per_dispatch = uint64_t(context_.properties().max_workgroup_count_x) * wg;
    for (const VkDescriptorSet set : sets) {
      // Each set binds both iterates (one read, one written): the second pass waits.
      if (set == sets[1]) stream_.barrier();
      for (uint64_t b = 0; b < n; b += per_dispatch) {
        const uint64_t count = std::min(per_dispatch, n - b);
        const PoissonJacobiSweepParams params{uint32_t(b), uint32_t(count), 0.0f, 0.0f, uint32_t(n), 1};
        stream_.dispatch(pipeline_, set, &params, uint32_t(div_up(count, wg)));
      }
    }
  }

  // One field of a batch: its free list, iterates and state, and their descriptor sets.
  struct Field {
    explicit Field(vk::Context& c)
        : free(c), needed(c), iterate{vk::StorageArray(c), vk::StorageArray(c)}, change(c) {}
    vk::StorageArray free, needed;
    std::array<vk::StorageArray, 2> iterate;
    vk::StorageArray change;
    std::array<VkDescriptorSet, 2> sets_for{};
    VkDescriptorSet decide_set = VK_NULL_HANDLE;
    std::array<uint32_t, 4> state = {0, 0, 0, 0};
    std::vector<uint32_t> list;  // its free vertices
  };

  Field& field(size_t b) {
    while (fields_.size() <= b) fields_.push_back(std::make_unique<Field>(context_));
    return *fields_[b];
  }

  void submit() {
    const uint32_t dispatches = stream_.dispatches();
    last_device_ms_ += std::max(stream_.submit_and_wait(), 0.0);
    stats_.dispatches += dispatches;
    ++stats_.submits;
  }

  vk::Context& context_;
  uint32_t workgroup_size_;
  uint32_t checks_per_submit_;
  vk::ComputePipeline pipeline_, decide_;
  vk::DescriptorSets sets_, decide_sets_;
  VkDescriptorSet decide_set_ = VK_NULL_HANDLE;
  vk::CommandStream stream_;
  // The system: set once.
  vk::StorageArray offsets_, neighbours_, weights_;
  vk::StorageArray free_, needed_;  // the kept mask's free list; the last run's needed values
  // Ping-pong iterates and the check sweep's change.
  std::array<vk::StorageArray, 2> iterate_;
  vk::StorageArray change_;
  std::array<VkDescriptorSet, 2> sets_for_{};
  uint64_t offsets_bytes_ = 4, entry_bytes_ = 4, free_bytes_ = 4, needed_bytes_ = 4, iterate_bytes_ = 4;
  std::vector<uint32_t> host_offsets_, host_neighbours_;  // the system's graph
  Lists lists_;                   // the kept mask's (free_ holds its free list)
  std::optional<Lists> pending_;  // do_set_fixed's, whose free list goes up with the next run
  // run_batch's fields (per field of the largest batch so far) and their descriptor sets.
  std::vector<std::unique_ptr<Field>> fields_;
  vk::DescriptorSets batch_sets_, batch_decide_sets_;
  PoissonJacobiVkStats stats_;
};

}  // namespace

std::unique_ptr<PoissonJacobiKernel> make_jacobi_vk(const PoissonJacobiVkOptions& options) {
  return std::make_unique<VkPoissonJacobiKernel>(vk::Context::shared(), options);
}

std::unique_ptr<PoissonJacobiKernel> make_jacobi_vk() { return make_jacobi_vk(PoissonJacobiVkOptions{}); }

PoissonJacobiVkStats jacobi_vk_stats(const PoissonJacobiKernel& kernel) {
  const auto* vk_kernel = dynamic_cast<const VkPoissonJacobiKernel*>(&kernel);
  return vk_kernel ? vk_kernel->stats() : PoissonJacobiVkStats{};
}

void jacobi_vk_fill_iterates(PoissonJacobiKernel& kernel, float value) {
  auto* vk_kernel = dynamic_cast<VkPoissonJacobiKernel*>(&kernel);
  if (!vk_kernel) {
    throw Error("morph", ErrorKind::kUsage, "jacobi_vk_fill_iterates: not a Vulkan kernel");
  }
  vk_kernel->fill_iterates(value);
}

}  // namespace kdsm::kernels
