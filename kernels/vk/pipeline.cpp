#include "kernels/vk/pipeline.h"

#include <algorithm>
#include <string>

#include "base/error.h"
#include "kernels/vk/check.h"
#include "kernels/vk/context.h"

namespace kdsm::vk {

uint32_t default_workgroup_size(const Context& context) {
  const uint32_t size = context.is_cpu() ? 64 : 128;
  return std::min(size, context.properties().max_workgroup_size_x);
}

ComputePipeline::ComputePipeline(Context& context, const PipelineSpec& spec)
    : device_(context.device()),
      name_(spec.name),
      storage_buffers_(spec.storage_buffers),
      uniform_mask_(spec.uniform_mask),
      push_bytes_(spec.push_constant_bytes),
      workgroup_size_(spec.workgroup_size ? spec.workgroup_size
                                          : default_workgroup_size(context)) {
  if (push_bytes_ > context.properties().max_push_constants_size) {
    throw Error("vulkan", ErrorKind::kUnsupported,
                std::string(name_) + ": push constants of " + std::to_string(push_bytes_) +
                    " bytes exceed the device's " +
                    std::to_string(context.properties().max_push_constants_size));
  }
  VkShaderModuleCreateInfo module_info{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  module_info.codeSize = spec.spirv.size_bytes();
  module_info.pCode = spec.spirv.data();
  check(vkCreateShaderModule(device_, &module_info, nullptr, &module_), "vkCreateShaderModule");

  std::vector<VkDescriptorSetLayoutBinding> bindings(storage_buffers_);
  for (uint32_t i = 0; i < storage_buffers_; ++i) {
    bindings[i].binding = i;
    bindings[i].descriptorType =
        is_uniform(i) ? VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    bindings[i].descriptorCount = 1;
    bindings[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
  }
  VkDescriptorSetLayoutCreateInfo set_info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  set_info.bindingCount = storage_buffers_;
  set_info.pBindings = bindings.data();
  check(vkCreateDescriptorSetLayout(device_, &set_info, nullptr, &set_layout_),
        "vkCreateDescriptorSetLayout");

  VkPushConstantRange push{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes_};
  VkPipelineLayoutCreateInfo layout_info{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  layout_info.setLayoutCount = 1;
  layout_info.pSetLayouts = &set_layout_;
  layout_info.pushConstantRangeCount = push_bytes_ ? 1 : 0;
  layout_info.pPushConstantRanges = &push;
  check(vkCreatePipelineLayout(device_, &layout_info, nullptr, &layout_),
        "vkCreatePipelineLayout");

  std::vector<uint32_t> constants = {workgroup_size_, context.properties().subgroup_size};
  constants.insert(constants.end(), spec.constants.begin(), spec.constants.end());
  std::vector<VkSpecializationMapEntry> entries(constants.size());
  for (uint32_t i = 0; i < entries.size(); ++i) entries[i] = {i, 4 * i, 4};
  VkSpecializationInfo specialization{uint32_t(entries.size()), entries.data(),
                                      constants.size() * sizeof(uint32_t), constants.data()};
  VkComputePipelineCreateInfo info{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  info.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
  info.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  info.stage.module = module_;
  info.stage.pName = "main";
  info.stage.pSpecializationInfo = &specialization;
  info.layout = layout_;
  check(vkCreateComputePipelines(device_, VK_NULL_HANDLE, 1, &info, nullptr, &pipeline_),
        (std::string("vkCreateComputePipelines (") + name_ + ")").c_str());
  context.check_validation(name_);
}

ComputePipeline::~ComputePipeline() {
  if (pipeline_) vkDestroyPipeline(device_, pipeline_, nullptr);
  if (layout_) vkDestroyPipelineLayout(device_, layout_, nullptr);
  if (set_layout_) vkDestroyDescriptorSetLayout(device_, set_layout_, nullptr);
  if (module_) vkDestroyShaderModule(device_, module_, nullptr);
}

DescriptorSets::DescriptorSets(Context& context, const ComputePipeline& pipeline)
    : device_(context.device()), pipeline_(pipeline) {
  add_pool();
}

DescriptorSets::~DescriptorSets() {
  for (VkDescriptorPool pool : pools_) vkDestroyDescriptorPool(device_, pool, nullptr);
}

void DescriptorSets::add_pool() {
  const VkDescriptorPoolSize sizes[2] = {
      {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, sets_per_pool_ * std::max(1u, pipeline_.storage_buffers())},
      {VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, sets_per_pool_ * std::max(1u, pipeline_.storage_buffers())},
  };
  VkDescriptorPoolCreateInfo info{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  info.maxSets = sets_per_pool_;
  info.poolSizeCount = 2;
  info.pPoolSizes = sizes;
  VkDescriptorPool pool = VK_NULL_HANDLE;
  check(vkCreateDescriptorPool(device_, &info, nullptr, &pool), "vkCreateDescriptorPool");
  pools_.push_back(pool);
}

VkDescriptorSet DescriptorSets::allocate(std::span<const BufferRange> buffers) {
  if (buffers.size() != pipeline_.storage_buffers()) {
    throw Error("vulkan", ErrorKind::kInternal,
                std::string(pipeline_.name()) + ": " + std::to_string(buffers.size()) +
                    " buffers bound, pipeline has " +
                    std::to_string(pipeline_.storage_buffers()));
  }
  const VkDescriptorSetLayout layout = pipeline_.set_layout();
  VkDescriptorSetAllocateInfo info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  info.descriptorSetCount = 1;
  info.pSetLayouts = &layout;
  VkDescriptorSet set = VK_NULL_HANDLE;
  for (;;) {
    info.descriptorPool = pools_[current_];
    const VkResult result = vkAllocateDescriptorSets(device_, &info, &set);
    if (result == VK_SUCCESS) break;
    if (result != VK_ERROR_OUT_OF_POOL_MEMORY && result != VK_ERROR_FRAGMENTED_POOL) {
      check(result, "vkAllocateDescriptorSets");
    }
    if (++current_ == pools_.size()) add_pool();
  }

  std::vector<VkDescriptorBufferInfo> infos(buffers.size());
  std::vector<VkWriteDescriptorSet> writes(buffers.size());
  for (size_t i = 0; i < buffers.size(); ++i) {
    infos[i] = {buffers[i].buffer, buffers[i].offset, buffers[i].range};
    writes[i] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    writes[i].dstSet = set;
    writes[i].dstBinding = uint32_t(i);
    writes[i].descriptorCount = 1;
    writes[i].descriptorType = pipeline_.is_uniform(uint32_t(i))
                                   ? VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER
                                   : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    writes[i].pBufferInfo = &infos[i];
  }
  vkUpdateDescriptorSets(device_, uint32_t(writes.size()), writes.data(), 0, nullptr);
  return set;
}

void DescriptorSets::reset() {
  for (VkDescriptorPool pool : pools_) {
    check(vkResetDescriptorPool(device_, pool, 0), "vkResetDescriptorPool");
  }
  current_ = 0;
}

}  // namespace kdsm::vk
