use fesknee::identify::{TrialSeries, stage2::ActiveProblem};
use std::path::Path;
fn main() {
    let file = fesknee::model::ModelFile::load(Path::new("out/model.json")).unwrap();
    let subject = fesknee::subject::Subject::load(Path::new("scenes/subjects/s1.toml")).unwrap();
    for name in ["fes-train", "fes-validation"] {
        let trial = fesknee::trial::Trial::load(Path::new(&format!("out/{name}.csv"))).unwrap();
        let prog = fesknee::stimulation::PulseTrain::load_csv(Path::new(&format!(
            "out/{name}-programme.csv"
        )))
        .unwrap();
        let leg = fesknee::engine::LegModel::load(Path::new("urdf/leg.urdf")).unwrap();
        let p =
            ActiveProblem::for_model(TrialSeries::of(&trial), prog, &subject, leg, &file).unwrap();
        let pred = p
            .predict(file.active.as_ref().unwrap(), file.activation.as_ref())
            .unwrap();
        let m = &p.evaluator.trial.angle_deg;
        let t = &trial.time_s;
        println!("{name}: rest {:.2}", p.rest.to_degrees());
        let mut k = 0;
        while k < m.len() {
            let end = (k + 20).min(m.len());
            let e: f64 = (k..end).map(|i| (m[i] - pred[i]).powi(2)).sum::<f64>() / (end - k) as f64;
            let mx = (k..end).map(|i| m[i]).fold(f64::MIN, f64::max);
            let px = (k..end).map(|i| pred[i]).fold(f64::MIN, f64::max);
            let mn = (k..end).map(|i| m[i]).fold(f64::MAX, f64::min);
            let pn = (k..end).map(|i| pred[i]).fold(f64::MAX, f64::min);
            println!(
                "t {:5.1} mse {:7.2}  meas {:6.2}..{:6.2}  pred {:6.2}..{:6.2}",
                t[k], e, mn, mx, pn, px
            );
            k = end;
        }
    }
}
