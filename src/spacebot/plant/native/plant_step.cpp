// The plant's integration step in C++ (spacebot/plant/plant.py; built by
// scripts/build_native.sh, loaded by spacebot/plant/native.py through ctypes).
//
// sb_advance integrates n plant steps of length h under held inputs: per step the VSCMG
// gimbal-rate servo torque (a digital inner loop at the plant rate), one classical RK4
// step of
//     dp_tb/dt = R_tb v_b,  dquat/dt = 1/2 quat (x) [omega_b, 0],  dq_int/dt = qdot,
//     dnu/dt = ABA(q, nu, tau, f_ext),
// and the tick's delta-velocity sums of the IMU's view. ABA is pinocchio's, compiled here
// from its headers (scripts/build_native.sh says why), and every other operation is
// written in the order of the numpy code it replaced (built with -ffp-contract=off, no
// fast-math), so the step is bit-identical to it: test/test_plant_physics.py checks it
// against that code, kept as test/plant_reference.py.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

namespace {
using pinocchio::Data;
using pinocchio::Model;
typedef std::vector<pinocchio::Force, Eigen::aligned_allocator<pinocchio::Force>> ForceVec;

// sb_advance's arguments, for a run on the worker thread (sb_advance_start)
struct Job {
  double* x;
  double* tau;
  const double *gimbal_rate_cmd, *wheel_torque;
  double gain;
  const double* torque_limit;
  int n;
  double h;
  const double* fext;
  double *acc, *work;
};

// The thread that runs sb_advance_start's jobs, one at a time (created at the first).
// A fork's child has none of its parent's threads: there `owner` is not the process, and
// the Worker is dropped (left allocated: its mutex may have been held at the fork).
struct Worker {
  pid_t owner = getpid();
  std::thread thread;
  std::mutex m;
  std::condition_variable cv;
  bool queued = false, quit = false;
  bool wake = false;               // sb_advance_prepare: a job comes soon, poll for it
  std::atomic<bool> posted{false}; // a job queued (what the woken worker polls)
  std::atomic<bool> busy{false};   // a job queued or running (sb_advance_wait polls it first)
  Job job;
  int rc = 0;
};

struct Plant {
  std::unique_ptr<Worker> worker;
  Model model;
  Data data;
  ForceVec fext;
  std::vector<int> idx_v_gimbal, idx_v_wheel;   // rotor DoF in nu (empty: no VSCMG)
  Eigen::VectorXd k[4], xs, q, v, tau, x0;
};

// dx/dt for x = [q, nu] (ReferencePlant._deriv of test/plant_reference.py)
void deriv(Plant& p, const double* x, bool with_fext, double* dx) {
  const int nq = p.model.nq, nv = p.model.nv;
  p.q = Eigen::Map<const Eigen::VectorXd>(x, nq);
  p.v = Eigen::Map<const Eigen::VectorXd>(x + nq, nv);
  if (with_fext)
    pinocchio::aba(p.model, p.data, p.q, p.v, p.tau, p.fext);
  else
    pinocchio::aba(p.model, p.data, p.q, p.v, p.tau);
  for (int i = 0; i < nv; ++i) dx[nq + i] = p.data.ddq[i];
  const double qx = x[3], qy = x[4], qz = x[5], qw = x[6];
  const double vx = x[nq], vy = x[nq + 1], vz = x[nq + 2];
  const double wx = x[nq + 3], wy = x[nq + 4], wz = x[nq + 5];
  const double tx = 2.0 * (qy * vz - qz * vy), ty = 2.0 * (qz * vx - qx * vz), tz = 2.0 * (qx * vy - qy * vx);
  dx[0] = vx + qw * tx + (qy * tz - qz * ty);   // R_tb v_b
  dx[1] = vy + qw * ty + (qz * tx - qx * tz);
  dx[2] = vz + qw * tz + (qx * ty - qy * tx);
  dx[3] = 0.5 * (qw * wx + qy * wz - qz * wy);  // 1/2 quat (x) [omega_b, 0]
  dx[4] = 0.5 * (qw * wy + qz * wx - qx * wz);
  dx[5] = 0.5 * (qw * wz + qx * wy - qy * wx);
  dx[6] = -0.5 * (qx * wx + qy * wy + qz * wz);
  for (int i = 7; i < nq; ++i) dx[i] = x[nq + 6 + (i - 7)];
}

// one RK4 step of length h, in place on x (p.tau and p.fext held)
void rk4(Plant& p, double* x, bool with_fext, double h) {
  const int nx = p.model.nq + p.model.nv;
  double *k1 = p.k[0].data(), *k2 = p.k[1].data(), *k3 = p.k[2].data(), *k4 = p.k[3].data();
  double* xs = p.xs.data();
  const double hh = 0.5 * h, h6 = h / 6.0;
  deriv(p, x, with_fext, k1);
  for (int i = 0; i < nx; ++i) xs[i] = x[i] + hh * k1[i];
  deriv(p, xs, with_fext, k2);
  for (int i = 0; i < nx; ++i) xs[i] = x[i] + hh * k2[i];
  deriv(p, xs, with_fext, k3);
  for (int i = 0; i < nx; ++i) xs[i] = x[i] + h * k3[i];
  deriv(p, xs, with_fext, k4);
  // x0 + (h / 6) * (k1 + 2 (k2 + k3) + k4), numpy's order
  for (int i = 0; i < nx; ++i) x[i] = x[i] + h6 * ((k1[i] + 2.0 * (k2[i] + k3[i])) + k4[i]);
}
}  // namespace

extern "C" {
// A Plant on a copy of the Python model (pinocchio.Model.saveToString's text archive,
// which round-trips every double), its k VSCMG units' gimbal and wheel DoF in nu.
// Null on failure (sb_last_error then says why).
static std::string g_error;

const char* sb_last_error() { return g_error.c_str(); }

void* sb_create(const char* text, long len, int k, const int* idx_v_gimbal, const int* idx_v_wheel) {
  try {
    Plant* p = new Plant();
    p->model.loadFromString(std::string(text, len));
    p->data = Data(p->model);
    p->fext.assign(p->model.njoints, pinocchio::Force::Zero());
    p->idx_v_gimbal.assign(idx_v_gimbal, idx_v_gimbal + k);
    p->idx_v_wheel.assign(idx_v_wheel, idx_v_wheel + k);
    const int nx = p->model.nq + p->model.nv;
    for (auto& kk : p->k) kk.resize(nx);
    p->xs.resize(nx);
    p->x0.resize(nx);
    p->tau.resize(p->model.nv);
    return p;
  } catch (const std::exception& e) {
    g_error = e.what();
    return nullptr;
  }
}

int sb_advance(void* handle, double* x, double* tau, const double* gimbal_rate_cmd,
               const double* wheel_torque, double gain, const double* torque_limit,
               int n, double h, const double* fext, double* acc, double* work);

// a fork's child drops the parent's Worker (see Worker)
void drop_inherited_worker(Plant* p) {
  if (p->worker && p->worker->owner != getpid()) p->worker.release();
}

// Polls (without the lock) until a job is posted or `until` passes.
static void spin_until_posted(Worker* w, std::chrono::steady_clock::time_point until) {
  while (!w->posted.load(std::memory_order_acquire) && std::chrono::steady_clock::now() < until) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
  }
}

// The Plant's worker thread, started at the first call (0; 1 when it cannot be).
static int start_worker(Plant* p) {
  drop_inherited_worker(p);
  try {
    if (!p->worker) {
      p->worker.reset(new Worker());
      Worker* w = p->worker.get();
      w->thread = std::thread([p, w] {
        std::unique_lock<std::mutex> lk(w->m);
        for (;;) {
          w->cv.wait(lk, [w] { return w->queued || w->quit || w->wake; });
          if (w->quit) return;
          if (!w->queued) {   // woken ahead of a job (sb_advance_prepare): poll for it, then sleep
            w->wake = false;
            lk.unlock();
            spin_until_posted(w, std::chrono::steady_clock::now() + std::chrono::milliseconds(1));
            lk.lock();
            if (!w->queued) continue;
          }
          w->queued = w->wake = false;
          w->posted.store(false, std::memory_order_relaxed);
          const Job j = w->job;
          lk.unlock();
          const int rc = sb_advance(p, j.x, j.tau, j.gimbal_rate_cmd, j.wheel_torque, j.gain,
                                    j.torque_limit, j.n, j.h, j.fext, j.acc, j.work);
          lk.lock();
          w->rc = rc;
          w->busy = false;
          w->cv.notify_all();
          // linger: poll for the next job for up to 1 ms before sleeping. A caller that
          // gives one job per control tick (`spacebot sim`: ~0.3 ms apart) then never
          // waits on a sleeping thread, and its sb_advance_prepare and sb_advance_start
          // make no system call (~16 us each on a virtual CPU to wake a sleeper)
          lk.unlock();
          spin_until_posted(w, std::chrono::steady_clock::now() + std::chrono::milliseconds(1));
          lk.lock();
        }
      });
    }
  } catch (const std::exception& e) {
    p->worker.reset();
    g_error = e.what();
    return 1;
  }
  return 0;
}

void sb_destroy(void* handle) {
  Plant* p = static_cast<Plant*>(handle);
  drop_inherited_worker(p);
  if (p->worker) {   // (after its job, if one runs)
    {
      std::unique_lock<std::mutex> lk(p->worker->m);
      p->worker->cv.wait(lk, [p] { return !p->worker->busy; });
      p->worker->quit = true;
    }
    p->worker->cv.notify_all();
    p->worker->thread.join();
  }
  delete p;
}

int sb_nq(void* handle) { return static_cast<Plant*>(handle)->model.nq; }
int sb_nv(void* handle) { return static_cast<Plant*>(handle)->model.nv; }
int sb_njoints(void* handle) { return static_cast<Plant*>(handle)->model.njoints; }

// n plant steps of length h, in place on x = [q, nu] (nq + nv).
//   tau (nv): the generalized torque; its gimbal and wheel entries are set per step
//     (servo) and left as the last step's, as the Python plant's self.tau.
//   gimbal_rate_cmd, wheel_torque (k): the servo's inputs; gain: its torque per rate
//     error [N m s/rad]; torque_limit (k) or null: the gimbal torque bound [N m].
//   fext (n x njoints x 6, [f, m] per joint in its frame) or null: held over each step.
//   acc (6): += [dv_b + h omega x v_b (midpoints), d omega_b] of each step.
//   work or null: += tau_int . (q_int(t+h) - q_int(t)) (held torques: their exact work).
// Returns 0, or 1 when pinocchio threw (sb_last_error says what; x is then partial).
int sb_advance(void* handle, double* x, double* tau, const double* gimbal_rate_cmd,
               const double* wheel_torque, double gain, const double* torque_limit,
               int n, double h, const double* fext, double* acc, double* work) {
  try {
  Plant& p = *static_cast<Plant*>(handle);
  const int nq = p.model.nq, nv = p.model.nv, nj = p.model.njoints;
  const int k = static_cast<int>(p.idx_v_gimbal.size());
  for (int s = 0; s < n; ++s) {
    for (int i = 0; i < k; ++i) {
      double tg = gain * (gimbal_rate_cmd[i] - x[nq + p.idx_v_gimbal[i]]);
      if (torque_limit) tg = std::min(std::max(tg, -torque_limit[i]), torque_limit[i]);
      tau[p.idx_v_gimbal[i]] = tg;
      tau[p.idx_v_wheel[i]] = wheel_torque[i];
    }
    p.tau = Eigen::Map<const Eigen::VectorXd>(tau, nv);
    const double* f = fext ? fext + static_cast<long>(s) * nj * 6 : nullptr;
    if (f)
      for (int j = 0; j < nj; ++j) {
        p.fext[j].linear() = Eigen::Map<const Eigen::Vector3d>(f + 6 * j);
        p.fext[j].angular() = Eigen::Map<const Eigen::Vector3d>(f + 6 * j + 3);
      }
    const double v0[6] = {x[nq], x[nq + 1], x[nq + 2], x[nq + 3], x[nq + 4], x[nq + 5]};
    if (work) p.x0 = Eigen::Map<const Eigen::VectorXd>(x, nq + nv);
    rk4(p, x, f != nullptr, h);
    const double* v1 = x + nq;
    // acc[0:3] += (v1 - v0) + h * cross(mean omega, mean v); acc[3:6] += v1w - v0w
    const double a0 = 0.5 * (v0[3] + v1[3]), a1 = 0.5 * (v0[4] + v1[4]), a2 = 0.5 * (v0[5] + v1[5]);
    const double b0 = 0.5 * (v0[0] + v1[0]), b1 = 0.5 * (v0[1] + v1[1]), b2 = 0.5 * (v0[2] + v1[2]);
    const double c[3] = {a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0};
    for (int i = 0; i < 3; ++i) acc[i] += (v1[i] - v0[i]) + h * c[i];
    for (int i = 3; i < 6; ++i) acc[i] += v1[i] - v0[i];
    if (work) {
      double w = 0.0;
      for (int i = 7; i < nq; ++i) w += tau[6 + (i - 7)] * (x[i] - p.x0[i]);
      *work += w;
    }
  }
  return 0;
  } catch (const std::exception& e) {   // (no exception may cross into C)
    g_error = e.what();
    return 1;
  }
}

// sb_advance on the Plant's worker thread: returns at once (0), or 2 when a job is
// still running (sb_advance_wait first). Every array must stay valid, and x, tau, acc
// and work untouched by the caller, until sb_advance_wait returns.
int sb_advance_start(void* handle, double* x, double* tau, const double* gimbal_rate_cmd,
                     const double* wheel_torque, double gain, const double* torque_limit,
                     int n, double h, const double* fext, double* acc, double* work) {
  Plant* p = static_cast<Plant*>(handle);
  if (start_worker(p)) return 1;
  Worker* w = p->worker.get();
  {
    std::lock_guard<std::mutex> lk(w->m);
    if (w->busy) return 2;
    w->job = Job{x, tau, gimbal_rate_cmd, wheel_torque, gain, torque_limit, n, h, fext, acc, work};
    w->queued = w->busy = true;
    w->posted.store(true, std::memory_order_release);
  }
  w->cv.notify_all();
  return 0;
}

// Wakes the worker ahead of the job sb_advance_start will give it: it then polls for the
// job for up to 1 ms instead of sleeping, so the job starts without the ~30 us a sleeping
// virtual CPU takes to wake. Returns 0 (1 when the worker cannot be started).
int sb_advance_prepare(void* handle) {
  Plant* p = static_cast<Plant*>(handle);
  if (start_worker(p)) return 1;
  Worker* w = p->worker.get();
  {
    std::lock_guard<std::mutex> lk(w->m);
    if (w->busy) return 0;
    w->wake = true;
  }
  w->cv.notify_all();
  return 0;
}

// Waits for sb_advance_start's job (at once if none): its sb_advance's return value.
// It polls for up to 1 ms first (a job's rest is ~0.1-0.3 ms; waking from a sleep costs
// ~50 us on a virtual CPU), then sleeps.
int sb_advance_wait(void* handle) {
  Plant* p = static_cast<Plant*>(handle);
  drop_inherited_worker(p);
  if (!p->worker) return 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(1);
  while (p->worker->busy.load(std::memory_order_acquire) && std::chrono::steady_clock::now() < until) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
  }
  std::unique_lock<std::mutex> lk(p->worker->m);
  p->worker->cv.wait(lk, [p] { return !p->worker->busy; });
  const int rc = p->worker->rc;
  p->worker->rc = 0;
  return rc;
}
}
