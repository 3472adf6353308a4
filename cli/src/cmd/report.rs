//! Figures of a training report.

use anyhow::Result;
use mmae_train::pipeline::Report;
use mmae_train::plot::{Curve, Panel, curves_png};
use std::path::Path;

/// Loss curves of every stage: RBM reconstruction errors and fine-tuning errors per epoch.
pub fn loss_curves(report: &Report, path: &Path) -> Result<()> {
    let mut panels = Vec::new();
    for r in &report.rbms {
        let pts = |f: &dyn Fn(&mmae_train::pretrain::RbmEpoch) -> f32| {
            r.epochs.iter().map(|e| (e.epoch as f64, f(e) as f64)).collect::<Vec<_>>()
        };
        panels.push(Panel {
            title: format!("{} reconstruction", r.name),
            x_label: "epoch".into(),
            y_label: "mean squared error".into(),
            log_y: true,
            curves: vec![
                Curve { label: "training".into(), points: pts(&|e| e.train_error) },
                Curve { label: "validation".into(), points: pts(&|e| e.validation_error) },
            ],
        });
    }
    for f in &report.finetune {
        let pts = |g: &dyn Fn(&mmae_train::finetune::EpochRecord) -> f64| {
            f.epochs.iter().map(|e| (e.epoch as f64, g(e))).collect::<Vec<_>>()
        };
        panels.push(Panel {
            title: format!("{} fine-tuning", f.model),
            x_label: "epoch".into(),
            y_label: "error (normalised units)".into(),
            log_y: true,
            curves: vec![
                Curve { label: "training loss / 100".into(), points: pts(&|e| e.train_loss / 100.0) },
                Curve {
                    label: "validation command (newest)".into(),
                    points: pts(&|e| e.validation.command_newest as f64),
                },
                Curve { label: "validation command (all)".into(), points: pts(&|e| e.validation.command_all as f64) },
                Curve { label: "validation laser".into(), points: pts(&|e| e.validation.laser as f64) },
            ],
        });
    }
    if panels.is_empty() {
        return Ok(());
    }
    curves_png(path, "training", &panels)?;
    Ok(())
}
