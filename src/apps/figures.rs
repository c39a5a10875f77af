//! Report figures as SVG files (plotters): measured against simulated angle with the residual,
//! convergence, the fuzzy passive moment and the active moment as slices (002 Fig. 13–15), the
//! stage-2 Pareto front. Every figure is [`SIZE`] pixels.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

/// Width and height of every figure (px).
pub const SIZE: (u32, u32) = (900, 640);

#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw the figure: {message}")]
pub struct FigureError {
    pub path: PathBuf,
    pub message: String,
}

/// A series to draw: label and points.
pub struct Line<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// `[min, max]` of values, widened when flat and by 5 % each side.
fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad)..(hi + pad)
}

/// One panel of lines on `area`.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    (x_desc, y_desc): (&str, &str),
    lines: &[Line],
) -> Result<(), String> {
    let xs = range(lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)));
    let ys = range(lines.iter().flat_map(|l| l.points.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(xs, ys)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, line) in lines.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                line.points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(line.label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    if lines.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn draw(
    path: &Path,
    f: impl FnOnce(&DrawingArea<SVGBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), FigureError> {
    let err = |message: String| FigureError {
        path: path.to_path_buf(),
        message,
    };
    let root = SVGBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    f(&root).map_err(err)?;
    root.present().map_err(|e| err(e.to_string()))
}

/// A trial: measured and simulated angle (top), the residual (bottom), and for an FES trial
/// the pulsewidth (middle).
pub fn trial(
    path: &Path,
    title: &str,
    time: &[f64],
    measured: &[f64],
    simulated: &[f64],
    pulsewidth: Option<&[f64]>,
) -> Result<(), FigureError> {
    let zip = |y: &[f64]| {
        time.iter()
            .copied()
            .zip(y.iter().copied())
            .collect::<Vec<_>>()
    };
    let residual: Vec<f64> = measured.iter().zip(simulated).map(|(m, s)| m - s).collect();
    draw(path, |root| {
        let (top, rest) = root.split_vertically(SIZE.1 / 2);
        let angles = [
            Line {
                label: "measured",
                points: zip(measured),
            },
            Line {
                label: "simulated",
                points: zip(simulated),
            },
        ];
        panel(&top, title, ("time (s)", "knee angle (deg)"), &angles)?;
        let residual = [Line {
            label: "residual",
            points: zip(&residual),
        }];
        match pulsewidth {
            Some(pw) => {
                let (mid, bottom) = rest.split_vertically(SIZE.1 / 4);
                panel(
                    &mid,
                    "stimulation",
                    ("time (s)", "pulsewidth (µs)"),
                    &[Line {
                        label: "pulsewidth",
                        points: zip(pw),
                    }],
                )?;
                panel(
                    &bottom,
                    "residual",
                    ("time (s)", "measured − simulated (deg)"),
                    &residual,
                )
            }
            None => panel(
                &rest,
                "residual",
                ("time (s)", "measured − simulated (deg)"),
                &residual,
            ),
        }
    })
}

/// [`trial`] of a prediction of `series` (the trial's samples from its first, at 0 s) under
/// `programme`, run from 0 s as the simulation did (none: a pendulum trial).
pub fn prediction(
    path: &Path,
    title: &str,
    series: &crate::identify::TrialSeries,
    predicted: &[f64],
    programme: Option<&crate::formats::stimulation::PulseTrain>,
) -> Result<(), FigureError> {
    let pw = programme.map(|p| series.time_s.iter().map(|&t| p.at(t)).collect::<Vec<_>>());
    trial(
        path,
        title,
        &series.time_s,
        &series.angle_deg,
        predicted,
        pw.as_deref(),
    )
}

/// Lines on one panel (convergence, surfaces as slices, a front).
pub fn lines(
    path: &Path,
    title: &str,
    axes: (&str, &str),
    lines: &[Line],
) -> Result<(), FigureError> {
    draw(path, |root| panel(root, title, axes, lines))
}

/// Two panels side by side (surface slices along each input).
pub fn two_panels(
    path: &Path,
    left: (&str, (&str, &str), &[Line]),
    right: (&str, (&str, &str), &[Line]),
) -> Result<(), FigureError> {
    draw(path, |root| {
        let (l, r) = root.split_horizontally(SIZE.0 / 2);
        panel(&l, left.0, left.1, left.2)?;
        panel(&r, right.0, right.1, right.2)
    })
}

/// Points (a Pareto front).
pub fn front(
    path: &Path,
    title: &str,
    axes: (&str, &str),
    points: &[(f64, f64)],
) -> Result<(), FigureError> {
    draw(path, |root| {
        let xs = range(points.iter().map(|p| p.0));
        let ys = range(points.iter().map(|p| p.1));
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(xs, ys)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(axes.0)
            .y_desc(axes.1)
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                points
                    .iter()
                    .map(|&p| Circle::new(p, 4, COLORS[0].filled())),
            )
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

/// Best MSE against evaluations for each fit.
pub fn convergence(
    path: &Path,
    runs: &[(&str, &[crate::model::Generation])],
) -> Result<(), FigureError> {
    let series: Vec<Line> = runs
        .iter()
        .map(|(label, history)| Line {
            label,
            points: history
                .iter()
                .filter_map(|g| {
                    let best = g.best_ever.filter(|&b| b > 0.0)?;
                    Some((g.evaluations as f64, best.log10()))
                })
                .collect(),
        })
        .collect();
    lines(
        path,
        "convergence",
        ("evaluations", "log10 best MSE (deg²)"),
        &series,
    )
}

/// A passive moment `moment(angle°, velocity °/s)` (Nm), named `what`, along the angle at
/// several velocities, and along the velocity at several angles.
pub fn passive_slices(
    path: &Path,
    moment: &dyn Fn(f64, f64) -> f64,
    what: &str,
) -> Result<(), FigureError> {
    let velocities = [-150.0, -75.0, 0.0, 75.0, 150.0];
    let angles = [-20.0, 0.0, 20.0, 40.0, 60.0];
    let labels_v: Vec<String> = velocities.iter().map(|v| format!("{v} °/s")).collect();
    let labels_a: Vec<String> = angles.iter().map(|a| format!("{a}°")).collect();
    let along_angle: Vec<Line> = velocities
        .iter()
        .zip(&labels_v)
        .map(|(&v, label)| Line {
            label,
            points: (0..=120)
                .map(|i| {
                    let a = -40.0 + i as f64;
                    (a, moment(a, v))
                })
                .collect(),
        })
        .collect();
    let along_velocity: Vec<Line> = angles
        .iter()
        .zip(&labels_a)
        .map(|(&a, label)| Line {
            label,
            points: (0..=120)
                .map(|i| {
                    let v = -300.0 + 5.0 * i as f64;
                    (v, moment(a, v))
                })
                .collect(),
        })
        .collect();
    two_panels(
        path,
        (
            &format!("{what} along the angle"),
            ("knee angle (deg)", "moment (Nm)"),
            &along_angle,
        ),
        (
            &format!("{what} along the velocity"),
            ("velocity (deg/s)", "moment (Nm)"),
            &along_velocity,
        ),
    )
}

/// The active moment at rest (θ̇ = 0) along its first input (activation, or pulsewidth for
/// the static model) at several angles, and along the angle at several inputs (002 Fig. 13–15
/// as slices).
pub fn active_slices(
    path: &Path,
    active: &crate::model::moments::fuzzy::FuzzyActive,
) -> Result<(), FigureError> {
    let (max, unit) = match active.stage() {
        Some(_) => (1.0, "activation"),
        None => (
            crate::formats::stimulation::MAX_PULSEWIDTH_US,
            "pulsewidth (µs)",
        ),
    };
    let angles = [10.0, 30.0, 50.0, 70.0];
    let inputs = [0.25, 0.5, 0.75, 1.0].map(|f| f * max);
    let labels_a: Vec<String> = angles.iter().map(|a| format!("{a}°")).collect();
    let labels_u: Vec<String> = inputs.iter().map(|u| format!("{u}")).collect();
    let along_input: Vec<Line> = angles
        .iter()
        .zip(&labels_a)
        .map(|(&a, label)| Line {
            label,
            points: (1..=100)
                .map(|i| {
                    let u = max * i as f64 / 100.0;
                    (u, active.eval_units(u, a, 0.0))
                })
                .collect(),
        })
        .collect();
    let along_angle: Vec<Line> = inputs
        .iter()
        .zip(&labels_u)
        .map(|(&u, label)| Line {
            label,
            points: (0..=100)
                .map(|i| {
                    let a = -20.0 + i as f64;
                    (a, active.eval_units(u, a, 0.0))
                })
                .collect(),
        })
        .collect();
    two_panels(
        path,
        (
            &format!("active moment along the {unit}"),
            (unit, "moment (Nm)"),
            &along_input,
        ),
        (
            "active moment along the angle",
            ("knee angle (deg)", "moment (Nm)"),
            &along_angle,
        ),
    )
}
