// The Vulkan runtime (kernels/vk/): device listing, validation messages as errors, the
// command stream, and behaviour with no device (NoDevice.*, run by CTest with
// VK_DRIVER_FILES pointing at nothing and KDSM_EXPECT_NO_DEVICE=1).
#include <gtest/gtest.h>

#include <cstdlib>
#include <numeric>

#include "base/error.h"
#include "kernels/devices.h"
#include "kernels/kernels.h"
#include "kernels/vk/buffer.h"
#include "kernels/vk/command_stream.h"
#include "kernels/vk/context.h"
#include "tests/lbs_random.h"
#include "tests/vk_test_env.h"

namespace kdsm {
namespace {

bool expect_no_device() {
  const char* e = std::getenv("KDSM_EXPECT_NO_DEVICE");
  return e && std::string(e) == "1";
}

class VkRuntime : public ::testing::Test {
 protected:
  void SetUp() override { KDSM_REQUIRE_VULKAN(); }
  void TearDown() override { test::expect_no_validation_messages(); }
};

TEST_F(VkRuntime, ListsDevicesWithTheirLimits) {
  const std::vector<kernels::DeviceInfo> devices = kernels::list_devices();
  ASSERT_FALSE(devices.empty());
  int best = 0;
  for (const auto& d : devices) {
    EXPECT_FALSE(d.name.empty());
    EXPECT_GE(d.subgroup_size, 1u);
    EXPECT_GE(d.max_storage_buffer_range, 1u << 27) << "spec minimum is 128 MiB";
    best += d.best;
  }
  EXPECT_EQ(best, 1);
  const vk::Context& context = vk::Context::shared();
  EXPECT_EQ(context.properties().name, devices[size_t(context.index())].name);
}

TEST_F(VkRuntime, ValidationMessagesBecomeErrors) {
  if (!vk::Instance::shared().validation()) {
    GTEST_SKIP() << "validation layers are off (set KDSM_VK_VALIDATION=1)";
  }
  vk::Context& context = vk::Context::shared();
  vk::make_invalid_call_for_test(context);
  try {
    context.check_validation("test");
    FAIL() << "an invalid Vulkan call produced no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kDevice);
    EXPECT_NE(std::string(e.what()).find("usage"), std::string::npos) << e.what();
  }
}

TEST_F(VkRuntime, CommandStreamRoundTripsDataAndTimesTheSubmit) {
  vk::Context& context = vk::Context::shared();
  // With KDSM_VK_FORCE_STAGING=1 (CTest staging.*) this goes through staging buffers.
  EXPECT_EQ(context.unified_memory(), !vk::options().force_staging && context.is_cpu());
  vk::StorageArray array(context);
  std::vector<uint32_t> data(100000);
  std::iota(data.begin(), data.end(), 7u);
  std::vector<uint32_t> back(data.size(), 0xdeadbeef);
  array.reserve(data.size() * 4);
  vk::CommandStream stream(context);
  for (int round = 0; round < 2; ++round) {  // the fence and command buffer are reused
    stream.begin();
    stream.upload(array, 0, data.data(), data.size() * 4);
    stream.download(array, 0, back.data(), back.size() * 4);
    const double ms = stream.submit_and_wait();
    EXPECT_EQ(back, data);
    if (context.timestamps()) {
      EXPECT_GE(ms, 0.0);
    }
    data[5] = 99;
  }
}

TEST(NoDevice, ContextReportsWhyAndVulkanBackendFailsClearly) {
  if (!expect_no_device()) GTEST_SKIP() << "only with KDSM_EXPECT_NO_DEVICE=1";
  std::string reason;
  EXPECT_EQ(vk::Context::try_shared(&reason), nullptr);
  EXPECT_FALSE(reason.empty());
  kernels::KernelOptions options;
  options.backend = kernels::Backend::kVulkan;
  try {
    kernels::make_kernels(options);
    FAIL() << "--backend vulkan worked without a device";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kDevice);
  }
}

TEST(NoDevice, AutoFallsBackToTheCpuPathWithANotice) {
  if (!expect_no_device()) GTEST_SKIP() << "only with KDSM_EXPECT_NO_DEVICE=1";
  kernels::Kernels k = kernels::make_kernels({});
  EXPECT_EQ(k.backend, kernels::Backend::kCpu);
  EXPECT_NE(k.notice.find("using the CPU backend"), std::string::npos) << k.notice;
  const test::RandomRig r = test::random_rig(64, 2, 3, 5);
  const std::vector<float> t = test::random_transforms(2, 3, 6);
  std::vector<float> out(2 * 64 * 3);
  k.lbs->set_rig(r.rig());
  EXPECT_NO_THROW(k.lbs->run(t, {}, out));
}

}  // namespace
}  // namespace kdsm
