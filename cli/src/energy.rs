//! Metabolic energy of a `gait sim` run: each muscle's four Wang et al. 2012 parts, averaged over
//! the run, and the whole-body rate and cost of transport.

use sim_core::{Model, Outputs};

/// Energy summed over the control steps of a run.
pub struct EnergyLedger {
    names: Vec<String>,
    /// Per muscle: activation, maintenance, shortening, work, J.
    parts_j: Vec<[f64; 4]>,
    basal_j: f64,
    duration_s: f64,
    body_mass_kg: f64,
    start_x_m: Option<f64>,
    end_x_m: f64,
}

impl EnergyLedger {
    /// An empty ledger for `model`'s muscles.
    pub fn new(model: &Model) -> Self {
        Self {
            names: model.muscles().iter().map(|m| m.name.clone()).collect(),
            parts_j: vec![[0.0; 4]; model.muscles().len()],
            basal_j: 0.0,
            duration_s: 0.0,
            body_mass_kg: model.total_mass_kg(),
            start_x_m: None,
            end_x_m: 0.0,
        }
    }

    /// Adds the rates of `outputs` held over the next `dt_s` seconds (the control step).
    pub fn add(&mut self, outputs: &Outputs, dt_s: f64) {
        for (parts, muscle) in self.parts_j.iter_mut().zip(&outputs.muscles) {
            let r = &muscle.metabolic_rate;
            for (part, rate) in
                parts
                    .iter_mut()
                    .zip([r.activation_w, r.maintenance_w, r.shortening_w, r.work_w])
            {
                *part += rate * dt_s;
            }
        }
        self.basal_j += outputs.basal_metabolic_rate_w * dt_s;
        self.duration_s += dt_s;
        self.start_x_m
            .get_or_insert(outputs.center_of_mass.position.x);
        self.end_x_m = outputs.center_of_mass.position.x;
    }

    /// The summary table: mean rate of each part per muscle, the sums, the basal rate, and the
    /// whole body per kilogram and per metre travelled (when the centre of mass moved > 0.5 m).
    pub fn report(&self, control_dt_s: f64) -> String {
        if self.names.is_empty() || self.duration_s <= 0.0 {
            return String::new();
        }
        let t = self.duration_s;
        let mut out = format!(
            "metabolic rate over {t:.3} s (Wang et al. 2012, rates sampled every {:.0} ms), mean W:\n",
            control_dt_s * 1e3
        );
        out.push_str(&format!(
            "{:<16} {:>11} {:>11} {:>11} {:>11} {:>11}\n",
            "muscle", "activation", "maintenance", "shortening", "work", "total"
        ));
        let mut sums = [0.0; 4];
        for (name, parts) in self.names.iter().zip(&self.parts_j) {
            let mean: Vec<f64> = parts.iter().map(|e| e / t).collect();
            for (sum, part) in sums.iter_mut().zip(parts) {
                *sum += part;
            }
            out.push_str(&format!(
                "{name:<16} {:>11.3} {:>11.3} {:>11.3} {:>11.3} {:>11.3}\n",
                mean[0],
                mean[1],
                mean[2],
                mean[3],
                mean.iter().sum::<f64>()
            ));
        }
        let muscles_w = sums.iter().sum::<f64>() / t;
        out.push_str(&format!(
            "{:<16} {:>11.3} {:>11.3} {:>11.3} {:>11.3} {:>11.3}\n",
            "all muscles",
            sums[0] / t,
            sums[1] / t,
            sums[2] / t,
            sums[3] / t,
            muscles_w
        ));
        let basal_w = self.basal_j / t;
        let body_w = muscles_w + basal_w;
        out.push_str(&format!(
            "basal (1.51 W/kg × {:.2} kg): {basal_w:.3} W; whole body: {body_w:.3} W = {:.3} W/kg",
            self.body_mass_kg,
            body_w / self.body_mass_kg
        ));
        let distance = self.end_x_m - self.start_x_m.unwrap_or(self.end_x_m);
        if distance.abs() > 0.5 {
            out.push_str(&format!(
                "; cost of transport {:.3} J/(kg·m) over {:.3} m of centre-of-mass travel",
                body_w * t / (self.body_mass_kg * distance.abs()),
                distance.abs()
            ));
        }
        out.push('\n');
        out
    }
}
