//! MATLAB `.fis` text files: export with MATLAB's keys in MATLAB's order (so MATLAB,
//! fuzzylite and scikit-fuzzy read them), import of the subset this engine runs
//! (mamdani; trimf, gaussmf, trapmf; AND/OR; weights; min/max/min/max or prod/max/prod/sum;
//! centroid).

use std::fmt::Write as _;

use super::{
    Clause, Connective, Fis, FisError, Inference, MAX_INPUTS, MAX_TERMS, Mf, Rule, Term, Variable,
};

/// The `.fis` text of `fis`. Numbers are written in their shortest exact form, so an import
/// gives back the same system bit for bit.
pub fn to_fis(fis: &Fis) -> String {
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "[System]");
    let _ = writeln!(w, "Name='{}'", fis.name);
    let _ = writeln!(w, "Type='mamdani'");
    let _ = writeln!(w, "Version=2.0");
    let _ = writeln!(w, "NumInputs={}", fis.inputs().len());
    let _ = writeln!(w, "NumOutputs=1");
    let _ = writeln!(w, "NumRules={}", fis.rules().len());
    let [and, imp, agg] = fis.inference().fis_methods();
    let _ = writeln!(w, "AndMethod='{and}'");
    let _ = writeln!(w, "OrMethod='max'");
    let _ = writeln!(w, "ImpMethod='{imp}'");
    let _ = writeln!(w, "AggMethod='{agg}'");
    let _ = writeln!(w, "DefuzzMethod='centroid'");
    for (i, v) in fis.inputs().iter().enumerate() {
        write_variable(w, &format!("Input{}", i + 1), v);
    }
    write_variable(w, "Output1", fis.output());
    let _ = writeln!(w, "\n[Rules]");
    for r in fis.rules() {
        let clauses: Vec<String> = r
            .antecedent
            .iter()
            .map(|c| match *c {
                Clause::Any => "0".to_string(),
                Clause::Is(t) => (t + 1).to_string(),
                Clause::IsNot(t) => format!("-{}", t + 1),
            })
            .collect();
        let op = match r.connective {
            Connective::And => 1,
            Connective::Or => 2,
        };
        let _ = writeln!(
            w,
            "{}, {} ({}) : {op}",
            clauses.join(" "),
            r.consequent + 1,
            r.weight
        );
    }
    s
}

fn write_variable(w: &mut String, section: &str, v: &Variable) {
    let _ = writeln!(w, "\n[{section}]");
    let _ = writeln!(w, "Name='{}'", v.name);
    let _ = writeln!(w, "Range=[{} {}]", v.range[0], v.range[1]);
    let _ = writeln!(w, "NumMFs={}", v.terms.len());
    for (j, t) in v.terms.iter().enumerate() {
        let params: Vec<String> = t.mf.params().iter().map(f64::to_string).collect();
        let _ = writeln!(
            w,
            "MF{}='{}':'{}',[{}]",
            j + 1,
            t.name,
            t.mf.matlab_name(),
            params.join(" ")
        );
    }
}

/// One `[Section]` with its `key=value` lines (and their line numbers).
struct Section {
    name: String,
    line: usize,
    entries: Vec<(String, String, usize)>,
}

impl Section {
    fn get(
        &self,
        key: &str,
        err: &dyn Fn(usize, String) -> FisError,
    ) -> Result<(&str, usize), FisError> {
        self.entries
            .iter()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, l)| (v.as_str(), *l))
            .ok_or_else(|| err(self.line, format!("[{}] has no `{key}`", self.name)))
    }
}

fn unquote(v: &str) -> &str {
    v.trim().trim_matches('\'')
}

fn numbers(text: &str) -> Option<Vec<f64>> {
    let inner = text.trim().strip_prefix('[')?.strip_suffix(']')?;
    inner
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().ok())
        .collect()
}

/// Parses `.fis` text; `path` labels errors, which carry the offending line.
pub fn from_fis(text: &str, path: &str) -> Result<Fis, FisError> {
    let err = |line: usize, message: String| FisError::File {
        path: path.to_string(),
        line,
        message,
    };
    let mut sections: Vec<Section> = Vec::new();
    let mut rule_lines: Vec<(usize, &str)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let t = raw.trim();
        if t.is_empty() || t.starts_with('%') || t.starts_with('#') {
            continue;
        }
        if let Some(name) = t.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
            sections.push(Section {
                name: name.to_string(),
                line,
                entries: Vec::new(),
            });
            continue;
        }
        let Some(section) = sections.last_mut() else {
            return Err(err(line, "text before the first [Section]".into()));
        };
        if section.name == "Rules" {
            rule_lines.push((line, t));
        } else {
            let (k, v) = t
                .split_once('=')
                .ok_or_else(|| err(line, format!("expected key=value, got `{t}`")))?;
            section
                .entries
                .push((k.trim().to_string(), v.trim().to_string(), line));
        }
    }
    let find = |name: &str| sections.iter().find(|s| s.name == name);
    let system = find("System").ok_or_else(|| err(1, "no [System] section".into()))?;
    let (name, _) = system.get("Name", &err)?;
    for (key, want) in [
        ("Type", "mamdani"),
        ("OrMethod", "max"),
        ("DefuzzMethod", "centroid"),
    ] {
        if let Ok((v, line)) = system.get(key, &err)
            && unquote(v) != want
        {
            return Err(err(
                line,
                format!("{key}='{}' is not supported (only '{want}')", unquote(v)),
            ));
        }
    }
    // The operator set: min/min/max or prod/prod/sum (absent keys take MATLAB's defaults).
    let keys = ["AndMethod", "ImpMethod", "AggMethod"];
    let mut methods = Inference::MinMax.fis_methods().map(String::from);
    let mut method_line = system.line;
    for (m, key) in methods.iter_mut().zip(keys) {
        if let Ok((v, line)) = system.get(key, &err) {
            *m = unquote(v).to_string();
            method_line = line;
        }
    }
    let inference = [Inference::MinMax, Inference::Product]
        .into_iter()
        .find(|i| i.fis_methods() == [&*methods[0], &*methods[1], &*methods[2]])
        .ok_or_else(|| {
            err(
                method_line,
                format!(
                    "AndMethod/ImpMethod/AggMethod '{}'/'{}'/'{}' are not supported (only \
                     'min'/'min'/'max' or 'prod'/'prod'/'sum')",
                    methods[0], methods[1], methods[2]
                ),
            )
        })?;
    let count = |key: &str| -> Result<usize, FisError> {
        let (v, line) = system.get(key, &err)?;
        v.parse()
            .map_err(|_| err(line, format!("{key} must be a whole number, got `{v}`")))
    };
    // Counts are checked against what the file holds before anything is read by them: a
    // damaged count (`NumMFs=999999999999999`) is an error, never an allocation.
    let (n_in, n_out) = (count("NumInputs")?, count("NumOutputs")?);
    let inputs_held = sections
        .iter()
        .filter(|s| s.name.starts_with("Input"))
        .count();
    if n_in == 0 || n_in > MAX_INPUTS.min(inputs_held) {
        let line = system.get("NumInputs", &err)?.1;
        return Err(err(
            line,
            format!(
                "NumInputs={n_in}, but a system has 1 to {MAX_INPUTS} inputs and the file has \
                 {inputs_held} [Input] sections"
            ),
        ));
    }
    if n_out != 1 {
        let line = system.get("NumOutputs", &err)?.1;
        return Err(err(
            line,
            format!("only one output is supported, got {n_out}"),
        ));
    }
    let variable = |section: &str| -> Result<Variable, FisError> {
        let s = find(section).ok_or_else(|| err(system.line, format!("no [{section}] section")))?;
        let (vname, _) = s.get("Name", &err)?;
        let (range, rline) = s.get("Range", &err)?;
        let range = match numbers(range).as_deref() {
            Some(&[lo, hi]) => [lo, hi],
            _ => {
                return Err(err(
                    rline,
                    format!("Range must be [min max], got `{range}`"),
                ));
            }
        };
        let (n, nline) = s.get("NumMFs", &err)?;
        let n: usize = n
            .parse()
            .map_err(|_| err(nline, format!("NumMFs must be a whole number, got `{n}`")))?;
        let held = s
            .entries
            .iter()
            .filter(|(k, _, _)| k.starts_with("MF"))
            .count();
        if n == 0 || n > MAX_TERMS.min(held) {
            return Err(err(
                nline,
                format!(
                    "NumMFs={n}, but a variable has 1 to {MAX_TERMS} terms and [{section}] has \
                     {held} MF lines"
                ),
            ));
        }
        let mut terms = Vec::with_capacity(n);
        for j in 1..=n {
            let (v, line) = s.get(&format!("MF{j}"), &err)?;
            // 'NB':'trimf',[-1 -0.5 0]
            let bad = || err(line, format!("expected 'name':'type',[params], got `{v}`"));
            let (tname, rest) = v.split_once(':').ok_or_else(bad)?;
            let (kind, params) = rest.split_once(',').ok_or_else(bad)?;
            let params = numbers(params).ok_or_else(bad)?;
            let mf = Mf::from_matlab(unquote(kind), &params).map_err(|m| err(line, m))?;
            terms.push(Term {
                name: unquote(tname).to_string(),
                mf,
            });
        }
        Ok(Variable {
            name: unquote(vname).to_string(),
            range,
            terms,
        })
    };
    let inputs = (1..=n_in)
        .map(|i| variable(&format!("Input{i}")))
        .collect::<Result<Vec<_>, _>>()?;
    let output = variable("Output1")?;
    if let Ok(n) = count("NumRules")
        && n != rule_lines.len()
    {
        let line = system.get("NumRules", &err)?.1;
        return Err(err(
            line,
            format!("NumRules={n} but [Rules] has {}", rule_lines.len()),
        ));
    }
    let rules = rule_lines
        .iter()
        .map(|&(line, t)| parse_rule(t, n_in).map_err(|m| err(line, m)))
        .collect::<Result<Vec<_>, _>>()?;
    Fis::new(unquote(name), inputs, output, rules)
        .and_then(|f| f.with_inference(inference))
        .map_err(|e| err(system.line, e.to_string()))
}

/// `1 -2 0, 3 (0.5) : 1` → antecedent terms (0 = any, negative = not), consequent, weight,
/// connective (1 = AND, 2 = OR).
fn parse_rule(t: &str, n_in: usize) -> Result<Rule, String> {
    let bad = || format!("expected `in1 .. inN, out (weight) : 1|2`, got `{t}`");
    let (lhs, rest) = t.split_once(',').ok_or_else(bad)?;
    let (mid, op) = rest.split_once(':').ok_or_else(bad)?;
    let (out, weight) = mid.split_once('(').ok_or_else(bad)?;
    let weight: f64 = weight
        .trim()
        .trim_end_matches(')')
        .trim()
        .parse()
        .map_err(|_| bad())?;
    let antecedent = lhs
        .split_whitespace()
        .map(|s| {
            let v: i64 = s.parse().map_err(|_| bad())?;
            Ok(match v {
                0 => Clause::Any,
                v if v > 0 => Clause::Is(v as usize - 1),
                v => Clause::IsNot(v.unsigned_abs() as usize - 1),
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    if antecedent.len() != n_in {
        return Err(format!(
            "{} antecedent terms for {n_in} inputs",
            antecedent.len()
        ));
    }
    let consequent: i64 = out.trim().parse().map_err(|_| bad())?;
    if consequent < 1 {
        return Err(format!(
            "consequent {consequent} is not supported (a positive output term)"
        ));
    }
    let connective = match op.trim() {
        "1" => Connective::And,
        "2" => Connective::Or,
        other => {
            return Err(format!(
                "connective must be 1 (AND) or 2 (OR), got `{other}`"
            ));
        }
    };
    Ok(Rule {
        antecedent,
        connective,
        weight,
        consequent: consequent as usize - 1,
    })
}
