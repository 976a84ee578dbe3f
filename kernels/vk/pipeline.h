#pragma once
// Compute pipelines and their descriptor sets (RAII). A pipeline is created once per
// kernel object and reused for every dispatch.
//
// Specialization constants every kdsm shader may declare:
//   constant_id 0: workgroup size (local_size_x_id = 0)
//   constant_id 1: the device's subgroup size
//   constant_id 2…: PipelineSpec::constants, in order
#include <vulkan/vulkan.h>

#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::vk {

class Context;

struct PipelineSpec {
  const char* name = "";              // for error messages
  std::span<const uint32_t> spirv;    // embedded SPIR-V (compute_shaders/*.comp)
  uint32_t storage_buffers = 0;       // bindings 0..n-1 of set 0: buffers
  uint32_t uniform_mask = 0;          // bit i set: binding i is a uniform buffer, else storage
  uint32_t push_constant_bytes = 0;   // size of the shader's push-constant block
  uint32_t workgroup_size = 0;        // 0: default_workgroup_size(context)
  std::span<const uint32_t> constants;  // values of constant_id 2, 3, … (shader-specific)
};

// 64 on CPU devices (lavapipe runs a workgroup as one SIMD loop; ≥ 64 amortises it),
// 128 on GPUs.
uint32_t default_workgroup_size(const Context& context);

class ComputePipeline {
 public:
  ComputePipeline(Context& context, const PipelineSpec& spec);
  ~ComputePipeline();
  ComputePipeline(const ComputePipeline&) = delete;
  ComputePipeline& operator=(const ComputePipeline&) = delete;

  VkPipeline handle() const { return pipeline_; }
  VkPipelineLayout layout() const { return layout_; }
  VkDescriptorSetLayout set_layout() const { return set_layout_; }
  uint32_t storage_buffers() const { return storage_buffers_; }
  bool is_uniform(uint32_t binding) const { return (uniform_mask_ >> binding) & 1u; }
  uint32_t push_constant_bytes() const { return push_bytes_; }
  uint32_t workgroup_size() const { return workgroup_size_; }
  const char* name() const { return name_; }

 private:
  VkDevice device_;
  const char* name_;
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
  uint32_t storage_buffers_;
  uint32_t uniform_mask_;
  uint32_t push_bytes_;
  uint32_t workgroup_size_;
};

struct BufferRange {
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceSize offset = 0;
  VkDeviceSize range = VK_WHOLE_SIZE;
};

// Descriptor sets for one pipeline, allocated per run and all released by reset(). Grows by
// adding pools, so sets already recorded stay valid until reset().
class DescriptorSets {
 public:
  DescriptorSets(Context& context, const ComputePipeline& pipeline);
  ~DescriptorSets();
  DescriptorSets(const DescriptorSets&) = delete;
  DescriptorSets& operator=(const DescriptorSets&) = delete;

  // A set whose binding i is buffers[i]; buffers.size() == pipeline.storage_buffers().
  VkDescriptorSet allocate(std::span<const BufferRange> buffers);
  void reset();

 private:
  void add_pool();
  VkDevice device_;
  const ComputePipeline& pipeline_;
  std::vector<VkDescriptorPool> pools_;
  size_t current_ = 0;
  uint32_t sets_per_pool_ = 64;
};

}  // namespace kdsm::vk
