//! Readable listings of a system: its variables and its rules, as the papers' Table 5.

use std::fmt::Write as _;

use super::{Clause, Connective, Fis};

/// Variables with ranges and terms, then the rules: a grid (first input × second input, cells
/// `(weight) TERM`) for a two-input AND system with one rule per cell, otherwise one line per rule.
pub fn describe(fis: &Fis) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "system `{}`: {} inputs, {} rules, and/implication/aggregation {}, {:?} centroid",
        fis.name,
        fis.inputs().len(),
        fis.rules().len(),
        fis.inference().fis_methods().join("/"),
        fis.defuzz()
    );
    for (role, v) in fis
        .inputs()
        .iter()
        .map(|v| ("input", v))
        .chain([("output", fis.output())])
    {
        let _ = writeln!(
            s,
            "{role} `{}` range [{} {}]",
            v.name, v.range[0], v.range[1]
        );
        for t in &v.terms {
            let p: Vec<String> = t.mf.params().iter().map(|x| format!("{x:.4}")).collect();
            let _ = writeln!(
                s,
                "    {:<4} {}[{}]",
                t.name,
                t.mf.matlab_name(),
                p.join(" ")
            );
        }
    }
    match grid(fis) {
        Some(g) => s.push_str(&g),
        None => s.push_str(&list(fis)),
    }
    s
}

fn grid(fis: &Fis) -> Option<String> {
    let [a, b] = fis.inputs() else { return None };
    let mut cells = vec![vec![None; b.terms.len()]; a.terms.len()];
    for r in fis.rules() {
        let (Connective::And, [Clause::Is(i), Clause::Is(j)]) =
            (r.connective, r.antecedent.as_slice())
        else {
            return None;
        };
        if cells[*i][*j].replace(r).is_some() {
            return None;
        }
    }
    let mut s = String::new();
    let _ = write!(s, "\n{:<10}", format!("{}\\{}", a.name, b.name));
    for t in &b.terms {
        let _ = write!(s, "{:>12}", t.name);
    }
    s.push('\n');
    for (i, row) in cells.iter().enumerate() {
        let _ = write!(s, "{:<10}", a.terms[i].name);
        for cell in row {
            let text = cell.map_or("-".to_string(), |r| {
                format!(
                    "({:.2}) {}",
                    r.weight,
                    fis.output().terms[r.consequent].name
                )
            });
            let _ = write!(s, "{text:>12}");
        }
        s.push('\n');
    }
    Some(s)
}

fn list(fis: &Fis) -> String {
    let mut s = String::from("\n");
    for (n, r) in fis.rules().iter().enumerate() {
        let op = match r.connective {
            Connective::And => " and ",
            Connective::Or => " or ",
        };
        let clauses: Vec<String> = r
            .antecedent
            .iter()
            .zip(fis.inputs())
            .filter_map(|(c, v)| match *c {
                Clause::Any => None,
                Clause::Is(t) => Some(format!("{} is {}", v.name, v.terms[t].name)),
                Clause::IsNot(t) => Some(format!("{} is not {}", v.name, v.terms[t].name)),
            })
            .collect();
        let out = fis.output();
        let _ = writeln!(
            s,
            "{:>4}. if {} then {} is {} ({:.2})",
            n + 1,
            clauses.join(op),
            out.name,
            out.terms[r.consequent].name,
            r.weight
        );
    }
    s
}
