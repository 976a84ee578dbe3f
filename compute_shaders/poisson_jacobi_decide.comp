#version 450
// The stop rule of the Jacobi solve, on the device (kernels/poisson_jacobi_vk.cpp), so one
// submit can hold several checks. After a check sweep has reduced its largest change into
// state[0] (compute_shaders/poisson_jacobi.comp), one invocation decides as jacobi_cpu
// does: it keeps the change as the last checked one (state[3]) and the sweeps so far
// (state[2]), and when the change is below the tolerance (a NaN never is) it raises the
// stop flag (state[1]) and zeroes the sweeps' indirect workgroup count (state[4]): every
// later sweep of the run is then a dispatch of no workgroups, and every later decision
// does nothing. Then it zeroes state[0] for the next check.
//
// binding 0  state  uint[8]  change bits, stopped, sweeps at the last check, its change
//                            bits, the sweeps' dispatch counts (x, y, z), pad
layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint kSubgroupSize = 8;  // unused here; set by the runtime
layout(std430, binding = 0) buffer State { uint state[]; };
layout(push_constant) uniform PoissonJacobiDecideParams {
  uint sweeps;      // sweeps done at this check
  float tolerance;
} p;

void main() {
  if (gl_GlobalInvocationID.x != 0 || state[1] != 0) return;
  const uint bits = state[0];
  state[3] = bits;
  state[2] = p.sweeps;
  if (uintBitsToFloat(bits) < p.tolerance) {
    state[1] = 1;
    state[4] = 0;
  }
  state[0] = 0;
}
