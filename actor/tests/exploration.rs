//! Exploration noise: the Gaussian's log-probability and entropy, Ornstein–Uhlenbeck
//! statistics, warm-up steps, and per-env seeding.

use gait_actor::exploration::{Exploration, ExplorationError, gaussian_log_prob};
use gait_proto::v1::exploration::Noise;
use gait_proto::v1::{GaussianPolicy, OrnsteinUhlenbeck};

fn ou(theta: f64, sigma: f64, random_steps: u32) -> Noise {
    Noise::OrnsteinUhlenbeck(OrnsteinUhlenbeck {
        theta,
        sigma,
        random_steps,
    })
}

#[test]
fn gaussian_log_prob_is_the_normal_density() {
    let mean = [0.3f32, -1.2, 0.0];
    let log_std = [-0.5f32, 0.2, -1.6];
    let action = [0.9f32, -2.0, 0.05];
    let mut direct = 0.0;
    for i in 0..3 {
        let sigma = f64::from(log_std[i]).exp();
        let d = f64::from(action[i] - mean[i]);
        let density =
            (-d * d / (2.0 * sigma * sigma)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt());
        direct += density.ln();
    }
    let got = gaussian_log_prob(&action, &mean, &log_std);
    assert!((got - direct).abs() < 1e-9, "{got} vs {direct}");
}

#[test]
fn gaussian_samples_mean_log_prob_is_minus_entropy() {
    let mut noise = Exploration::new(&Noise::Gaussian(GaussianPolicy {}), 2, 3, 1, 2).unwrap();
    assert!(noise.is_gaussian());
    let mean = [0.5f32, -0.25, 0.0];
    let log_std = [-0.7f32, 0.0, 0.4];
    // Entropy of a diagonal Gaussian: Σ ½ ln(2πe) + log σ_i.
    let entropy: f64 = log_std
        .iter()
        .map(|&s| 0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E).ln() + f64::from(s))
        .sum();
    let n = 200_000;
    let (mut sum, mut sum_a, mut sum_sq) = (0.0, [0.0f64; 3], [0.0f64; 3]);
    let mut action = [0.0f32; 3];
    for k in 0..n {
        let lp = noise.sample(k % 2, &mean, &log_std, &mut action).unwrap();
        assert!((f64::from(lp) - gaussian_log_prob(&action, &mean, &log_std)).abs() < 1e-5);
        sum += f64::from(lp);
        for i in 0..3 {
            sum_a[i] += f64::from(action[i]);
            sum_sq[i] += f64::from(action[i] - mean[i]).powi(2);
        }
    }
    // The log-prob's standard deviation is √(3/2) (½ Σ z² with 3 χ² components): the mean
    // of 200,000 is within ±0.01 with a wide margin.
    let mean_lp = sum / n as f64;
    assert!(
        (mean_lp + entropy).abs() < 0.01,
        "mean log-prob {mean_lp}, entropy {entropy}"
    );
    for i in 0..3 {
        let sigma = f64::from(log_std[i]).exp();
        assert!((sum_a[i] / n as f64 - f64::from(mean[i])).abs() < 0.01 * sigma);
        let std = (sum_sq[i] / n as f64).sqrt();
        assert!(
            (std / sigma - 1.0).abs() < 0.01,
            "component {i}: std {std} vs σ {sigma}"
        );
    }
}

/// x_{t+1} = (1 − θ)x_t + σε: in the stationary state Var = (1 − θ)²Var + σ², so
/// Var = σ²/(1 − (1 − θ)²) = σ²/(2θ − θ²); the lag-1 autocorrelation is 1 − θ.
#[test]
fn ornstein_uhlenbeck_stationary_std_and_autocorrelation() {
    let (theta, sigma) = (0.15, 0.2);
    let mut noise = Exploration::new(&ou(theta, sigma, 0), 1, 2, 5, 0).unwrap();
    assert!(!noise.is_gaussian());
    let zero = [0.0f32; 2];
    let mut action = [0.0f32; 2];
    for _ in 0..1000 {
        noise.sample(0, &zero, &[], &mut action);
    }
    let n = 400_000;
    let (mut sum, mut sum_sq, mut lag) = ([0.0f64; 2], [0.0f64; 2], [0.0f64; 2]);
    let mut previous = action;
    for _ in 0..n {
        assert!(noise.sample(0, &zero, &[], &mut action).is_none());
        for i in 0..2 {
            let x = f64::from(action[i]);
            sum[i] += x;
            sum_sq[i] += x * x;
            lag[i] += x * f64::from(previous[i]);
        }
        previous = action;
    }
    let expected = sigma / (2.0 * theta - theta * theta).sqrt();
    for i in 0..2 {
        let mean = sum[i] / n as f64;
        let var = sum_sq[i] / n as f64 - mean * mean;
        let std = var.sqrt();
        assert!(mean.abs() < 0.03, "component {i}: mean {mean}");
        assert!(
            (std / expected - 1.0).abs() < 0.03,
            "component {i}: std {std} vs {expected}"
        );
        let rho = (lag[i] / n as f64 - mean * mean) / var;
        assert!(
            (rho - (1.0 - theta)).abs() < 0.01,
            "component {i}: autocorrelation {rho}"
        );
    }
}

#[test]
fn ornstein_uhlenbeck_adds_to_the_policy_and_resets_to_zero() {
    let mut noise = Exploration::new(&ou(0.5, 0.0, 0), 2, 1, 5, 0).unwrap();
    let mut action = [0.0f32];
    // σ = 0: the state stays 0 and the action is the policy's.
    noise.sample(1, &[0.25], &[], &mut action);
    assert_eq!(action, [0.25]);
    // Two processes on the same stream: one reset after 50 steps. Step 51 is
    // x = (1 − θ)x₅₀ + σε without the reset and σε with it, so they differ by (1 − θ)x₅₀.
    let theta = 0.3;
    let mut reset = Exploration::new(&ou(theta, 1.0, 0), 1, 1, 5, 0).unwrap();
    let mut kept = reset.clone();
    let (mut a, mut b) = ([0.0f32], [0.0f32]);
    for _ in 0..50 {
        reset.sample(0, &[0.0], &[], &mut a);
        kept.sample(0, &[0.0], &[], &mut b);
    }
    assert_eq!(a, b);
    let x50 = f64::from(b[0]);
    assert!(x50.abs() > 1e-3);
    reset.reset(0);
    reset.sample(0, &[0.0], &[], &mut a);
    kept.sample(0, &[0.0], &[], &mut b);
    let difference = f64::from(b[0]) - f64::from(a[0]);
    assert!(
        (difference - (1.0 - theta) * x50).abs() < 1e-6,
        "{difference} vs {x50}"
    );
}

#[test]
fn warm_up_steps_are_uniform_in_the_unit_box() {
    let random_steps = 20_000;
    let mut noise = Exploration::new(&ou(0.15, 0.2, random_steps), 1, 3, 5, 0).unwrap();
    let policy = [0.9f32, 0.9, 0.9];
    let mut action = [0.0f32; 3];
    let (mut sum, mut sum_sq) = (0.0f64, 0.0f64);
    for _ in 0..random_steps {
        noise.sample(0, &policy, &[], &mut action);
        for &a in &action {
            assert!((-1.0..=1.0).contains(&a));
            sum += f64::from(a);
            sum_sq += f64::from(a) * f64::from(a);
        }
    }
    let n = f64::from(random_steps * 3);
    // U(−1, 1): mean 0, variance 1/3.
    assert!((sum / n).abs() < 0.02);
    assert!((sum_sq / n - 1.0 / 3.0).abs() < 0.01);
    // Then the policy plus the small noise.
    noise.sample(0, &policy, &[], &mut action);
    assert!(action.iter().all(|&a| (a - 0.9).abs() < 1.0));
}

#[test]
fn streams_differ_per_env_and_actor_and_repeat_per_seed() {
    let draw = |env: usize, seed: u64, actor: u64| {
        let mut noise =
            Exploration::new(&Noise::Gaussian(GaussianPolicy {}), 2, 1, seed, actor).unwrap();
        let mut a = [0.0f32];
        noise.sample(env, &[0.0], &[0.0], &mut a);
        a[0]
    };
    assert_eq!(draw(0, 1, 1), draw(0, 1, 1));
    assert_ne!(draw(0, 1, 1), draw(1, 1, 1));
    assert_ne!(draw(0, 1, 1), draw(0, 1, 2));
    assert_ne!(draw(0, 1, 1), draw(0, 2, 1));
}

#[test]
fn unusable_ornstein_uhlenbeck_parameters_are_rejected() {
    for (theta, sigma) in [
        (0.0, 0.2),
        (2.0, 0.2),
        (0.15, -1.0),
        (f64::NAN, 0.2),
        (0.15, f64::INFINITY),
    ] {
        let error = Exploration::new(&ou(theta, sigma, 0), 1, 1, 0, 0).unwrap_err();
        assert!(matches!(error, ExplorationError::OrnsteinUhlenbeck { .. }));
    }
}
