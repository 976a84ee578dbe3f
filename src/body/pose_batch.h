#pragma once
// A batch of per-pose jobs threaded over poses (cloth/drape.h run_drape, sim/ground_truth.h
// run_ground_truth): compute(i) makes pose i's result; a kdsm::Error it throws is that
// pose's failure (the result's `error`, no `positions`) and the batch goes on; done(i, r)
// takes each result as it comes, in no fixed order, serialised; an exception from done
// stops the batch and is rethrown once the poses in flight finish.
//
// team_inside: with fewer poses than threads, run them one at a time with every thread
// left to the OpenMP regions inside compute (a simulation of one pose uses them).
#include <omp.h>

#include <cstddef>
#include <exception>
#include <mutex>
#include <utility>

#include "base/error.h"

namespace kdsm::body {

template <class Result, class Compute, class Done>
void run_pose_batch(size_t count, int threads, bool team_inside, Compute&& compute, Done&& done) {
  std::mutex lock;
  std::exception_ptr failure;
  const int n = threads > 0 ? threads : omp_get_max_threads();
  auto one = [&](size_t i) {
    try {
      {
        std::lock_guard<std::mutex> guard(lock);
        if (failure) return;
      }
      Result r;
      try {
        r = compute(i);
      } catch (const Error& e) {  // this pose failed: reported, the batch goes on
        r.positions.clear();
        r.error = e.what();
      }
      std::lock_guard<std::mutex> guard(lock);
      if (!failure) done(i, std::move(r));
    } catch (...) {  // the callback failed (e.g. a full disk): the batch stops
      std::lock_guard<std::mutex> guard(lock);
      if (!failure) failure = std::current_exception();
    }
  };
  if (team_inside && count < size_t(n)) {
    const int saved = omp_get_max_threads();
    omp_set_num_threads(n);
    for (size_t i = 0; i < count; ++i) one(i);
    omp_set_num_threads(saved);
  } else {
#pragma omp parallel for schedule(dynamic, 1) num_threads(n)
    for (size_t i = 0; i < count; ++i) one(i);
  }
  if (failure) std::rethrow_exception(failure);
}

}  // namespace kdsm::body
