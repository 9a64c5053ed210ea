#include "eval/sweep_decision.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

namespace cmx {

SweepObjective ParseObjective(const std::string& text) {
  SweepObjective o;
  o.columns.clear();
  std::stringstream ss(text);
  for (std::string c; std::getline(ss, c, ',');) {
    if (ReportColumnIndex(c) < 0) {
      std::string all;
      for (const ReportColumn& k : ReportColumns()) all += (all.empty() ? "" : ", ") + std::string(k.name);
      throw std::invalid_argument("--objective: unknown column \"" + c + "\" (one of " + all + ")");
    }
    o.columns.push_back(c);
  }
  if (o.columns.empty()) throw std::invalid_argument("--objective: give report columns col1,col2,... (e.g. targets_met,adds_mm,seg_iou)");
  return o;
}

namespace {

std::string ShortKey(const std::string& k) { return k.substr(k.find_last_of('.') + 1); }

std::string CellName(const std::vector<std::string>& axes, const std::vector<std::string>& key) {
  std::string s;
  for (size_t a = 0; a < axes.size(); ++a) s += (a ? ", " : "") + ShortKey(axes[a]) + " " + key[a];
  return s;
}

const ReportColumn& Col(const std::string& name) { return ReportColumns()[static_cast<size_t>(ReportColumnIndex(name))]; }

// The value as compared: rounded to the report's decimals; non-finite = worst.
double Rounded(double v, int decimals) {
  if (!std::isfinite(v)) return NAN;
  const double s = std::pow(10.0, decimals);
  return std::round(v * s) / s;
}

// <0: a better, >0: b better, 0: equal on every objective column.
int Compare(const SweepCellScore& a, const SweepCellScore& b, const SweepObjective& o, int decimals) {
  for (size_t c = 0; c < o.columns.size(); ++c) {
    const double x = Rounded(a.objective[c], decimals), y = Rounded(b.objective[c], decimals);
    const bool fx = std::isfinite(x), fy = std::isfinite(y);
    if (fx != fy) return fx ? -1 : 1;
    if (!fx || x == y) continue;
    const bool hi = HigherIsBetter(o.columns[c]);
    return (hi ? x > y : x < y) ? -1 : 1;
  }
  return 0;
}

std::string Value(const SweepCellScore& s, size_t c, const SweepObjective& o, int decimals) {
  if (o.columns[c] == "targets_met") return std::to_string(s.targets_met) + " of " + std::to_string(s.runs);
  return Fixed(s.objective[c], decimals);
}

// "ADD-S [mm] 3.20 against 3.50" on the first objective column where the two differ.
std::string Margin(const SweepCellScore& a, const SweepCellScore& b, const SweepObjective& o, int decimals) {
  for (size_t c = 0; c < o.columns.size(); ++c) {
    if (Rounded(a.objective[c], decimals) == Rounded(b.objective[c], decimals)) continue;
    if (!std::isfinite(a.objective[c]) && !std::isfinite(b.objective[c])) continue;
    std::string m = std::string(Col(o.columns[c]).header) + " " + Value(a, c, o, decimals) + " against " + Value(b, c, o, decimals);
    if (o.columns[c] != "targets_met" && std::isfinite(a.objective[c]) && std::isfinite(b.objective[c]))
      m += " (" + Fixed(std::abs(a.objective[c] - b.objective[c]), decimals) + " better)";
    return m;
  }
  return "no difference on the objective";
}

std::string Summary(const SweepCellScore& s, const SweepObjective& o, int decimals) {
  std::string t;
  for (size_t c = 0; c < o.columns.size(); ++c)
    t += (c ? ", " : "") + std::string(Col(o.columns[c]).header) + " " + Value(s, c, o, decimals);
  return t;
}

SweepScopeDecision DecideScope(const std::vector<ReportRow>& rows, const std::string& scope, const std::vector<std::string>& axes,
                               const SweepObjective& o, const std::vector<std::string>& default_key, int decimals) {
  std::vector<std::vector<std::string>> keys;
  std::vector<std::vector<const ReportRow*>> members;
  for (const ReportRow& r : rows) {
    if (!scope.empty() && r.scene != scope) continue;
    std::vector<std::string> key;
    for (const auto& a : axes) key.push_back(r.param(a));
    const auto it = std::find(keys.begin(), keys.end(), key);
    if (it == keys.end()) {
      keys.push_back(key);
      members.push_back({&r});
    } else {
      members[static_cast<size_t>(it - keys.begin())].push_back(&r);
    }
  }
  SweepScopeDecision d;
  d.scope = scope;
  for (size_t k = 0; k < keys.size(); ++k) {
    SweepCellScore s;
    s.key = keys[k];
    s.runs = static_cast<int>(members[k].size());
    for (const ReportRow* r : members[k]) s.targets_met += r->targets.all() ? 1 : 0;
    for (const std::string& c : o.columns) {
      std::vector<double> v;
      for (const ReportRow* r : members[k]) v.push_back(r->value(c));
      s.objective.push_back(MeanFinite(v));
      double lo = NAN, hi = NAN;
      for (double x : v)
        if (std::isfinite(x)) lo = std::isfinite(lo) ? std::min(lo, x) : x, hi = std::isfinite(hi) ? std::max(hi, x) : x;
      s.lowest.push_back(lo);
      s.highest.push_back(hi);
    }
    if (!default_key.empty()) {
      s.is_default = true;
      for (size_t a = 0; a < axes.size(); ++a) s.is_default &= SameParameterValue(s.key[a], default_key[a]);
    }
    d.ranked.push_back(std::move(s));
  }
  // Best first; equal objectives in the axes' natural order (deterministic).
  std::stable_sort(d.ranked.begin(), d.ranked.end(), [&](const SweepCellScore& a, const SweepCellScore& b) {
    const int c = Compare(a, b, o, decimals);
    if (c != 0) return c < 0;
    for (size_t i = 0; i < a.key.size(); ++i)
      if (a.key[i] != b.key[i]) return LessNatural(a.key[i], b.key[i]);
    return false;
  });
  for (size_t i = 0; i < d.ranked.size(); ++i)
    d.rank.push_back(i > 0 && Compare(d.ranked[i - 1], d.ranked[i], o, decimals) == 0 ? d.rank.back() : static_cast<int>(i) + 1);
  d.tied = static_cast<int>(std::count(d.rank.begin(), d.rank.end(), 1));
  for (size_t i = 0; i < d.ranked.size(); ++i)
    if (d.ranked[i].is_default) d.default_rank = static_cast<int>(i);
  return d;
}

}  // namespace

SweepDecision DecideSweep(const std::vector<ReportRow>& rows, const std::vector<std::string>& axes, const SweepObjective& objective,
                          const Json& defaults, int decimals) {
  SweepDecision d;
  d.axes = axes;
  d.objective = objective;
  std::vector<std::string> default_key;
  for (const std::string& a : axes) {
    const size_t dot = a.find('.');
    const Json* v = nullptr;
    if (dot != std::string::npos && defaults.is_object() && defaults.contains(a.substr(0, dot)) &&
        defaults[a.substr(0, dot)].contains(a.substr(dot + 1)))
      v = &defaults[a.substr(0, dot)][a.substr(dot + 1)];
    if (!v) {
      default_key.clear();
      break;
    }
    default_key.push_back(v->is_string() ? v->get<std::string>() : v->dump());
  }
  std::set<std::string> scenes;
  for (const ReportRow& r : rows) scenes.insert(r.scene);
  d.scopes.push_back(DecideScope(rows, "", axes, objective, default_key, decimals));
  if (scenes.size() > 1)
    for (const std::string& s : scenes) d.scopes.push_back(DecideScope(rows, s, axes, objective, default_key, decimals));

  // The sentence: the best cell over all runs, on how many scenes it is best, its margins.
  const SweepScopeDecision& all = d.scopes.front();
  std::ostringstream s;
  const SweepCellScore& best = all.ranked.front();
  int runs = 0;
  for (const SweepCellScore& c : all.ranked) runs += c.runs;
  if (all.tied > 1) {
    s << all.tied << " cells tie for best over all " << runs << " runs (";
    for (int i = 0; i < all.tied; ++i) s << (i ? "; " : "") << CellName(axes, all.ranked[static_cast<size_t>(i)].key);
    s << "): " << Summary(best, objective, decimals) << ".";
  } else {
    s << CellName(axes, best.key) << " is best over all " << runs << " runs (" << Summary(best, objective, decimals) << ")";
    if (all.ranked.size() > 1)
      s << "; the runner-up, " << CellName(axes, all.ranked[1].key) << ", is behind on "
        << Margin(best, all.ranked[1], objective, decimals);
    s << ".";
  }
  if (scenes.size() > 1) {
    int wins = 0;
    for (size_t k = 1; k < d.scopes.size(); ++k)
      for (int i = 0; i < d.scopes[k].tied; ++i) wins += d.scopes[k].ranked[static_cast<size_t>(i)].key == best.key ? 1 : 0;
    s << " It is best (or tied best) on " << wins << " of " << scenes.size() << " scenes.";
  }
  if (all.default_rank == 0)
    s << " It is the default of cmx run.";
  else if (all.default_rank > 0)
    s << " The default (" << CellName(axes, all.ranked[static_cast<size_t>(all.default_rank)].key) << ") ranks "
      << all.rank[static_cast<size_t>(all.default_rank)] << " of " << all.ranked.size()
      << (std::count(all.rank.begin(), all.rank.end(), all.rank[static_cast<size_t>(all.default_rank)]) > 1 ? " (tied)" : "")
      << ", behind on "
      << Margin(best, all.ranked[static_cast<size_t>(all.default_rank)], objective, decimals) << ".";
  else
    s << " The default parameters are not a cell of this sweep.";
  d.sentence = s.str();
  return d;
}

std::string SweepDecisionMarkdown(const SweepDecision& d, int decimals) {
  std::ostringstream md;
  md << "## Which cell is best\n\n" << d.sentence << "\n\nObjective: ";
  for (size_t c = 0; c < d.objective.columns.size(); ++c)
    md << (c ? ", then " : "") << Col(d.objective.columns[c]).header << " (" << (HigherIsBetter(d.objective.columns[c]) ? "higher" : "lower")
       << " is better)";
  md << "; values compared at " << decimals << " decimals, equal ones are ties. Each cell is the mean of the runs in it "
     << "(`runs`); brackets give the lowest and highest run where there are several (seeds, noise models). "
     << "**default** marks the default parameters of cmx run.\n";
  for (const SweepScopeDecision& s : d.scopes) {
    md << "\n### " << (s.scope.empty() ? "All runs" : s.scope) << "\n\n| rank |";
    for (const auto& a : d.axes) md << " " << ShortKey(a) << " |";
    md << " runs |";
    for (const auto& c : d.objective.columns) md << " " << Col(c).header << " |";
    md << "\n|---:|";
    for (size_t a = 0; a < d.axes.size(); ++a) md << "---|";
    md << "---:|";
    for (size_t c = 0; c < d.objective.columns.size(); ++c) md << "---:|";
    md << "\n";
    for (size_t i = 0; i < s.ranked.size(); ++i) {
      const SweepCellScore& c = s.ranked[i];
      const bool tie = std::count(s.rank.begin(), s.rank.end(), s.rank[i]) > 1;
      md << "| " << s.rank[i] << (tie ? " (tie)" : "") << " |";
      for (size_t a = 0; a < d.axes.size(); ++a) md << " " << c.key[a] << (a + 1 == d.axes.size() && c.is_default ? " **default**" : "") << " |";
      md << " " << c.runs << " |";
      for (size_t k = 0; k < d.objective.columns.size(); ++k) {
        std::string v = Value(c, k, d.objective, decimals);
        if (c.runs > 1 && d.objective.columns[k] != "targets_met" && std::isfinite(c.lowest[k]) && c.lowest[k] != c.highest[k])
          v += " (" + Fixed(c.lowest[k], decimals) + "–" + Fixed(c.highest[k], decimals) + ")";
        md << " " << v << " |";
      }
      md << "\n";
    }
  }
  return md.str();
}

Json SweepDecisionJson(const SweepDecision& d, int decimals) {
  Json j = Json::object();
  j["axes"] = d.axes;
  j["objective"] = d.objective.columns;
  j["sentence"] = d.sentence;
  Json scopes = Json::array();
  for (const SweepScopeDecision& s : d.scopes) {
    Json js = {{"scope", s.scope.empty() ? "all" : s.scope},
               {"tied", s.tied},
               {"default_rank", s.default_rank < 0 ? Json(nullptr) : Json(s.rank[static_cast<size_t>(s.default_rank)])}};  // 1 = best
    Json cells = Json::array();
    for (const SweepCellScore& c : s.ranked) {
      Json jc = Json::object();
      Json cell = Json::object();
      for (size_t a = 0; a < d.axes.size(); ++a) cell[d.axes[a]] = c.key[a];
      jc["cell"] = cell;
      jc["rank"] = s.rank[static_cast<size_t>(&c - s.ranked.data())];
      jc["runs"] = c.runs;
      jc["runs_meeting_targets"] = c.targets_met;
      jc["is_default"] = c.is_default;
      for (size_t k = 0; k < d.objective.columns.size(); ++k) {
        auto num = [&](double v) { return std::isfinite(v) ? Json(Rounded(v, decimals)) : Json(nullptr); };
        jc[d.objective.columns[k]] = {{"mean", num(c.objective[k])}, {"lowest", num(c.lowest[k])}, {"highest", num(c.highest[k])}};
      }
      cells.push_back(jc);
    }
    js["ranked"] = cells;
    scopes.push_back(js);
  }
  j["scopes"] = scopes;
  return j;
}

}  // namespace cmx
