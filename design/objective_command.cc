#include "design/objective_command.h"

#include <sys/wait.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>

namespace springbok::design {
namespace {

// Longest program output quoted in an error message (characters).
constexpr std::size_t kMaxQuoted = 400;

std::string Trim(const std::string& s) {
  std::size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

// A whole-string number, or false.
bool ParseNumber(const std::string& text, double* out) {
  const std::string t = Trim(text);
  if (t.empty()) return false;
  char* end = nullptr;
  *out = std::strtod(t.c_str(), &end);
  return end == t.c_str() + t.size();
}

// A flat JSON object {"key": number, ...}; strings as values are skipped, nesting is rejected.
bool ParseFlatJson(const std::string& text, std::map<std::string, double>* out) {
  std::size_t i = 0;
  auto skip = [&] {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
  };
  auto read_string = [&](std::string* s) {
    if (i >= text.size() || text[i] != '"') return false;
    const std::size_t close = text.find('"', i + 1);
    if (close == std::string::npos) return false;
    *s = text.substr(i + 1, close - i - 1);
    i = close + 1;
    return true;
  };
  skip();
  if (i >= text.size() || text[i++] != '{') return false;
  skip();
  if (i < text.size() && text[i] == '}') return ++i, skip(), i == text.size();
  while (true) {
    std::string key;
    skip();
    if (!read_string(&key)) return false;
    skip();
    if (i >= text.size() || text[i++] != ':') return false;
    skip();
    if (i < text.size() && text[i] == '"') {
      std::string ignored;
      if (!read_string(&ignored)) return false;
    } else {
      const char* start = text.c_str() + i;
      char* end = nullptr;
      const double v = std::strtod(start, &end);
      if (end == start) return false;
      (*out)[key] = v;
      i += end - start;
    }
    skip();
    if (i >= text.size()) return false;
    if (text[i] == ',') {
      ++i;
      continue;
    }
    if (text[i++] != '}') return false;
    skip();
    return i == text.size();
  }
}

std::string Quote(const std::string& s) {
  return "'" + (s.size() > kMaxQuoted ? s.substr(s.size() - kMaxQuoted) : s) + "'";
}

}  // namespace

ObjectiveReading ParseObjectiveOutput(const std::string& output) {
  // The last non-empty line.
  std::string line;
  std::size_t end = output.size();
  while (end > 0) {
    const std::size_t start = output.rfind('\n', end - 1);
    const std::size_t b = start == std::string::npos ? 0 : start + 1;
    line = Trim(output.substr(b, end - b));
    if (!line.empty() || b == 0) break;
    end = b - 1;
  }
  ObjectiveReading r;
  if (line.empty()) throw std::invalid_argument("printed nothing");
  if (line.front() == '{') {
    std::map<std::string, double> fields;
    if (!ParseFlatJson(line, &fields)) {
      throw std::invalid_argument("last line " + Quote(line) + " is not a flat JSON object");
    }
    const auto value = fields.find("value");
    if (value == fields.end()) {
      throw std::invalid_argument("last line " + Quote(line) + " has no number \"value\"");
    }
    r.value = value->second;
    const auto sd = fields.find("std");
    if (sd != fields.end()) r.std = sd->second;
  } else if (!ParseNumber(line, &r.value)) {
    throw std::invalid_argument("last line " + Quote(line) + " is not a number");
  }
  if (!std::isfinite(r.value)) {
    throw std::invalid_argument("value in " + Quote(line) + " is not finite");
  }
  if (!std::isfinite(r.std) || r.std < 0.0) {
    throw std::invalid_argument("std in " + Quote(line) + " is not a finite number >= 0");
  }
  return r;
}

std::string ObjectiveCommandLine(const std::string& command, const Eigen::VectorXd& x) {
  std::string line = command;
  char buf[40];
  for (int i = 0; i < x.size(); ++i) {
    std::snprintf(buf, sizeof(buf), " %.17g", x[i]);
    line += buf;
  }
  return line;
}

ObjectiveReading RunObjectiveCommand(const std::string& command, const Eigen::VectorXd& x) {
  const std::string line = ObjectiveCommandLine(command, x);
  std::fflush(nullptr);
  std::FILE* pipe = ::popen(line.c_str(), "r");
  if (!pipe) throw std::runtime_error("objective command `" + line + "` could not be started");
  std::string output;
  char buf[4096];
  for (std::size_t got; (got = std::fread(buf, 1, sizeof(buf), pipe)) > 0;) output.append(buf, got);
  const int status = ::pclose(pipe);
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const std::string how = status != -1 && WIFEXITED(status)
                                ? "exited with status " + std::to_string(WEXITSTATUS(status))
                                : "terminated abnormally";
    throw std::runtime_error("objective command `" + line + "` " + how + "; it printed " +
                             Quote(Trim(output)));
  }
  try {
    return ParseObjectiveOutput(output);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("objective command `" + line + "` gave no usable value: " + e.what() +
                             "; it printed " + Quote(Trim(output)));
  }
}

}  // namespace springbok::design
