#pragma once
// Kill tests: run a tool, SIGKILL it after a delay drawn from a seeded schedule, and let the
// test check what it left on disk. The schedule is fixed by its seed, so a failure replays.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <fcntl.h>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace rasr::test {

// Starts argv[0] with `argv` (stdout and stderr to /dev/null); returns its pid.
inline pid_t spawn(const std::vector<std::string>& argv) {
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error("cannot start " + argv[0]);
  return pid;
}

// Waits for `pid`; its exit status, or -signal when a signal ended it.
inline int wait_for(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

// Runs to completion; returns the exit status and the wall time.
inline int run_to_end(const std::vector<std::string>& argv, double* seconds = nullptr) {
  const auto start = std::chrono::steady_clock::now();
  const int status = wait_for(spawn(argv));
  if (seconds) *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return status;
}

// Starts the command and SIGKILLs it after `delay` seconds (if it is still running). Returns true
// when the kill landed, false when the command had already finished.
inline bool run_and_kill(const std::vector<std::string>& argv, double delay) {
  const pid_t pid = spawn(argv);
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(delay);
  int status = 0;
  while (std::chrono::steady_clock::now() < until) {
    if (::waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ::kill(pid, SIGKILL);
  return wait_for(pid) == -SIGKILL;
}

// `count` kill delays in [0, span) seconds, from a fixed seed.
inline std::vector<double> kill_schedule(std::uint32_t seed, std::size_t count, double span) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> at(0.0, span);
  std::vector<double> out(count);
  for (auto& d : out) d = at(rng);
  return out;
}

}  // namespace rasr::test
