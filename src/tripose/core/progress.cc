#include "tripose/core/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "tripose/core/error.h"

namespace tripose {

void ProgressOptions::Check() const {
  TRIPOSE_CHECK(percent_step > 0 && percent_step <= 100,
                "ProgressOptions: percent_step must be in (0, 100], got " << percent_step);
  TRIPOSE_CHECK(redraw_seconds >= 0, "ProgressOptions: redraw_seconds must be >= 0, got " << redraw_seconds);
  TRIPOSE_CHECK(bar_width >= 0 && bar_width <= 200,
                "ProgressOptions: bar_width must be in [0, 200], got " << bar_width);
}

std::string FormatDuration(double s) {
  if (!std::isfinite(s) || s < 0) return "--";
  const int64_t t = static_cast<int64_t>(std::llround(s));
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%lldh%02lldm", static_cast<long long>(t / 3600),
                  static_cast<long long>((t / 60) % 60));
  else if (t >= 60)
    std::snprintf(buf, sizeof buf, "%lldm%02llds", static_cast<long long>(t / 60), static_cast<long long>(t % 60));
  else
    std::snprintf(buf, sizeof buf, "%llds", static_cast<long long>(t));
  return buf;
}

ProgressBar::ProgressBar(std::string label, int64_t total, ProgressOptions options, std::ostream* os)
    : label_(std::move(label)), total_(total), options_(options), os_(os ? os : &std::cerr) {
  options_.Check();
  TRIPOSE_CHECK(total_ > 0, "ProgressBar '" << label_ << "': total must be positive, got " << total_);
  style_ = options_.style;
  if (style_ == ProgressOptions::Style::kAuto)
    style_ = (os_ == &std::cerr && ::isatty(STDERR_FILENO)) ? ProgressOptions::Style::kTerminal
                                                            : ProgressOptions::Style::kLines;
  start_ = std::chrono::steady_clock::now();
  last_draw_ = start_ - std::chrono::hours(1);
  next_line_done_ = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(total_ * options_.percent_step / 100.0)));
}

ProgressBar::~ProgressBar() {
  if (!finished_) {
    try {
      Finish(suffix_);
    } catch (...) {
    }
  }
}

double ProgressBar::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

double ProgressBar::EtaSeconds() const {
  if (done_ <= 0) return -1;
  return ElapsedSeconds() / static_cast<double>(done_) * static_cast<double>(total_ - done_);
}

std::string ProgressBar::Render(const std::string& suffix) const {
  std::ostringstream ss;
  const double frac = static_cast<double>(done_) / static_cast<double>(total_);
  ss << label_ << " ";
  if (options_.bar_width > 0) {
    const int filled = static_cast<int>(std::floor(frac * options_.bar_width));
    ss << '[' << std::string(filled, '#') << std::string(options_.bar_width - filled, '.') << "] ";
  }
  char pct[16];
  std::snprintf(pct, sizeof pct, "%3d%%", static_cast<int>(std::floor(frac * 100.0)));
  const double el = ElapsedSeconds();
  char rate[32];
  std::snprintf(rate, sizeof rate, "%.1f/s", el > 0 ? done_ / el : 0.0);
  ss << pct << "  " << done_ << "/" << total_ << "  " << rate;
  if (done_ < total_)
    ss << "  ETA " << FormatDuration(EtaSeconds());
  else
    ss << "  " << FormatDuration(el);
  if (!suffix.empty()) ss << "  " << suffix;
  return ss.str();
}

void ProgressBar::Update(int64_t done, const std::string& suffix) {
  if (finished_) return;
  done_ = std::clamp<int64_t>(done, 0, total_);
  suffix_ = suffix;
  switch (style_) {
    case ProgressOptions::Style::kSilent:
    case ProgressOptions::Style::kAuto:
      return;
    case ProgressOptions::Style::kTerminal: {
      const auto now = std::chrono::steady_clock::now();
      if (std::chrono::duration<double>(now - last_draw_).count() < options_.redraw_seconds && done_ < total_) return;
      last_draw_ = now;
      // "\033[K" clears what is left of a longer previous line.
      *os_ << '\r' << Render(suffix) << "\033[K" << std::flush;
      ++writes_;
      return;
    }
    case ProgressOptions::Style::kLines: {
      if (done_ < next_line_done_ || done_ >= total_) return;  // the 100% line is Finish()'s
      *os_ << Render(suffix) << '\n' << std::flush;
      ++writes_;
      const int64_t step =
          std::max<int64_t>(1, static_cast<int64_t>(std::ceil(total_ * options_.percent_step / 100.0)));
      while (next_line_done_ <= done_) next_line_done_ += step;
      return;
    }
  }
}

void ProgressBar::Finish(const std::string& suffix) {
  if (finished_) return;
  finished_ = true;
  if (style_ == ProgressOptions::Style::kSilent) return;
  const std::string& s = suffix.empty() ? suffix_ : suffix;
  if (style_ == ProgressOptions::Style::kTerminal)
    *os_ << '\r' << Render(s) << "\033[K\n" << std::flush;
  else
    *os_ << Render(s) << '\n' << std::flush;
  ++writes_;
}

std::string ProgressStyleName(ProgressOptions::Style s) {
  switch (s) {
    case ProgressOptions::Style::kAuto:
      return "auto";
    case ProgressOptions::Style::kTerminal:
      return "terminal";
    case ProgressOptions::Style::kLines:
      return "lines";
    case ProgressOptions::Style::kSilent:
      return "silent";
  }
  return "auto";
}

ProgressOptions::Style ParseProgressStyle(const std::string& s, const std::string& where) {
  if (s == "auto") return ProgressOptions::Style::kAuto;
  if (s == "terminal") return ProgressOptions::Style::kTerminal;
  if (s == "lines") return ProgressOptions::Style::kLines;
  if (s == "silent") return ProgressOptions::Style::kSilent;
  TRIPOSE_FAIL(where << ": progress style must be auto, terminal, lines or silent, got '" << s << "'");
}

}  // namespace tripose
