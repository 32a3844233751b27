// ProgressBar: a one-line progress report with a rate and an ETA on stderr.
//
// On a terminal the line is redrawn in place ("\r") at most every
// `redraw_seconds`; otherwise (a log file, a pipe, CI) a full line is printed
// each time another `percent_step` percent of the work is done, so logs stay
// short. The label and a free-form suffix (e.g. "loss 0.0123") are shown:
//   train epoch 3/10 [#######.............]  35%  1400/4000  512.3/s  ETA 5s  loss 0.0123
// Not thread safe: update it from one thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <iosfwd>
#include <string>

namespace tripose {

struct ProgressOptions {
  enum class Style { kAuto, kTerminal, kLines, kSilent };
  Style style = Style::kAuto;   // kAuto: kTerminal when stderr is a TTY, else kLines
  double percent_step = 10.0;   // kLines: print a line every this many percent (0 < step <= 100)
  double redraw_seconds = 0.1;  // kTerminal: minimum seconds between redraws
  int bar_width = 20;           // characters of the bar
  void Check() const;
};

// The style's name ("auto", "terminal", "lines", "silent") and back; an
// unknown name is Error("<where>: progress style must be ...").
std::string ProgressStyleName(ProgressOptions::Style style);
ProgressOptions::Style ParseProgressStyle(const std::string& name, const std::string& where);

// "1h02m", "3m05s", "12s", "--" for a negative or non-finite time.
std::string FormatDuration(double seconds);

class ProgressBar {
 public:
  // `total` units of work (> 0). `os` defaults to std::cerr.
  ProgressBar(std::string label, int64_t total, ProgressOptions options = {}, std::ostream* os = nullptr);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  // Sets the amount done (clamped to [0, total]) and the suffix text.
  void Update(int64_t done, const std::string& suffix = "");
  // Prints the final state (100% or where it stopped) and ends the line.
  // Called by the destructor when not called before.
  void Finish(const std::string& suffix = "");

  double ElapsedSeconds() const;
  // Estimated seconds left from the mean rate so far; -1 before any progress.
  double EtaSeconds() const;
  int64_t done() const { return done_; }
  int64_t total() const { return total_; }
  // Lines (or redraws) written so far.
  int64_t writes() const { return writes_; }
  bool terminal() const { return style_ == ProgressOptions::Style::kTerminal; }

 private:
  std::string Render(const std::string& suffix) const;

  std::string label_;
  int64_t total_;
  ProgressOptions options_;
  ProgressOptions::Style style_;
  std::ostream* os_;
  std::chrono::steady_clock::time_point start_, last_draw_;
  int64_t done_ = 0;
  int64_t next_line_done_ = 0;  // kLines: next threshold
  int64_t writes_ = 0;
  bool finished_ = false;
  std::string suffix_;
};

}  // namespace tripose
