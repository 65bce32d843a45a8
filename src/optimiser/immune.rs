//! The immune algorithm of docs/model.md (paper §3.2): antibodies (v, C_f2, C_r2), affinity 1/F,
//! concentration, stimulation, cloning of the best half, shrinking mutation, clone
//! suppression and refresh of the other half.
//!
//! Deterministic: every random draw happens on one thread, in a fixed order, from a seeded
//! ChaCha RNG; only the evaluations run in parallel, and their results are collected in
//! order. The same seed gives bit-identical results whatever the number of threads.

use super::bounds::{coordinates, point, Bounds, BoundsError};
use crate::model::{Figures, Metrics, OperatingPoint};
use crate::objective::{Evaluation, LimitedBy, Objective};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, OnceLock};
use thiserror::Error;

/// The algorithm's settings; defaults are docs/model.md's (values the paper leaves open marked *
/// there).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImmuneConfig {
    /// Population size N.
    pub population: usize,
    /// Generations G.
    pub generations: usize,
    /// Clones per selected antibody M (the first stays the parent).
    pub clones: usize,
    /// Share of the population selected for cloning (0.5: the best half).
    pub clone_fraction: f64,
    /// Probability that a clone's coordinate mutates, p_m.
    pub mutation_probability: f64,
    /// Normalised distance below which two antibodies count as similar (concentration).
    pub similarity_threshold: f64,
    /// Weight α of affinity in stimulation.
    pub alpha: f64,
    /// Weight β of concentration in stimulation.
    pub beta: f64,
    /// RNG seed.
    pub seed: u64,
    /// Stop once the best affinity has not improved for this many generations; 0 = never.
    pub convergence_generations: usize,
    /// The same rule on a counted field (a finite number of bumps) when
    /// `convergence_generations` is 0; 0 = never. A counted field's search settles within a
    /// few tens of generations (BENCHMARKS.md, issue 12, session 3: with 10 on 6-bump
    /// fields, J within 2.3e-4 and F within 0.3 % of the 200-generation result, at about a
    /// fifth of its evaluations), while an unbounded field (the paper's runs) keeps its G.
    pub counted_convergence_generations: usize,
    /// Abandon a mutant's simulation as soon as it provably scores worse than its parent
    /// (an exact shortcut: results are identical either way, only faster).
    pub abandon_losing_mutants: bool,
    /// Leave out of each candidate's run the figures its objective does not read (the
    /// comfort and safety figures under the paper's F); the best point is evaluated again
    /// with every figure when it is asked for ([`ImmuneOptimiser::best`]), so what is
    /// published is complete. Exact: the search is the same either way
    /// (`skipping_unread_figures_changes_no_result`). Not a parameter: it exists to test
    /// that claim.
    #[serde(default = "yes")]
    pub skip_unread_figures: bool,
}

fn yes() -> bool {
    true
}

impl Default for ImmuneConfig {
    fn default() -> Self {
        Self {
            population: 30,
            generations: 200,
            clones: 10,
            clone_fraction: 0.5,
            mutation_probability: 0.7,
            similarity_threshold: 0.2,
            alpha: 1.0,
            beta: 1.0,
            seed: 1,
            convergence_generations: 0,
            counted_convergence_generations: 10,
            abandon_losing_mutants: true,
            skip_unread_figures: true,
        }
    }
}

/// Why the optimiser cannot start.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OptimiserError {
    /// The bounds are empty or non-positive.
    #[error(transparent)]
    Bounds(#[from] BoundsError),
    /// A setting is out of range.
    #[error("optimiser setting {name} {rule}")]
    Config {
        /// Setting name.
        name: &'static str,
        /// What it must be.
        rule: &'static str,
    },
}

impl ImmuneConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), OptimiserError> {
        let fail = |name, rule| Err(OptimiserError::Config { name, rule });
        if self.population < 2 {
            return fail("population", "must be at least 2");
        }
        if self.clones < 1 {
            return fail("clones", "must be at least 1");
        }
        if !(self.clone_fraction > 0.0 && self.clone_fraction <= 1.0) {
            return fail("clone_fraction", "must be in (0, 1]");
        }
        if !(0.0..=1.0).contains(&self.mutation_probability) {
            return fail("mutation_probability", "must be in [0, 1]");
        }
        if !(self.similarity_threshold.is_finite() && self.similarity_threshold >= 0.0) {
            return fail("similarity_threshold", "must be finite and >= 0");
        }
        if !(self.alpha.is_finite() && self.beta.is_finite()) {
            return fail("alpha/beta", "must be finite");
        }
        Ok(())
    }

    /// Number of antibodies selected for cloning: ⌈fraction · N⌉, at most N.
    pub fn selected(&self) -> usize {
        ((self.clone_fraction * self.population as f64).ceil() as usize).clamp(1, self.population)
    }
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// All G generations ran.
    Generations,
    /// The best affinity stopped improving (convergence rule).
    Converged,
    /// The caller stopped it (its time budget, say).
    Stopped,
}

/// One generation's summary.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenerationTrace {
    /// Generation number, 1-based (0 is the initial population).
    pub generation: usize,
    /// Best antibody ever seen so far, with the figures its run computed
    /// ([`Evaluation::figures`]: in paper mode not the comfort and safety figures, which
    /// [`ImmuneOptimiser::best`] adds).
    pub best: Evaluation,
    /// Mean affinity of this generation's population.
    pub mean_affinity: f64,
    /// Objective evaluations so far (simulations actually run).
    pub evaluations: u64,
}

/// The immune optimiser for one objective: holds its population between generations, so a
/// caller can step it, stop it, and continue it later (warm start).
pub struct ImmuneOptimiser {
    objective: Arc<Objective>,
    bounds: Bounds,
    config: ImmuneConfig,
    rng: ChaCha8Rng,
    population: Vec<Evaluation>,
    /// The best antibody as the search scored it (its figures may be only the search's).
    best: Evaluation,
    /// `best` with every figure, evaluated on first request: one run per best point asked
    /// for, not one per change of the best (a serial run, with the other threads idle).
    best_complete: OnceLock<Evaluation>,
    trace: Vec<GenerationTrace>,
    generation: usize,
    evaluations: u64,
    stale_generations: usize,
    /// What limits the best point, and the point it was found for (see
    /// [`ImmuneOptimiser::update_best_limited_by`]).
    best_limit: Option<(OperatingPoint, LimitedBy)>,
}

/// The evaluation of a point the simulation refuses: the worst possible score.
fn worst(p: OperatingPoint) -> Evaluation {
    Evaluation {
        point: p,
        metrics: Metrics::default(),
        objective: f64::INFINITY,
        affinity: 0.0,
        paper_objective: f64::INFINITY,
        violation: f64::INFINITY,
        feasible: false,
        figures: Figures::Comfort,
    }
}

/// Whether `a` is strictly better than `b` (higher affinity; NaN never wins).
fn better(a: &Evaluation, b: &Evaluation) -> bool {
    // A non-finite objective (a diverged run, a NaN metric) never wins, and any finite one
    // beats it: otherwise a NaN first antibody would stay best, no comparison replacing it.
    let finite = |e: &Evaluation| e.objective.is_finite() && !e.affinity.is_nan();
    finite(a) && (!finite(b) || a.affinity > b.affinity)
}

impl ImmuneOptimiser {
    /// Starts a run: the population is `seeds` (earlier solutions, clamped into the bounds;
    /// at most N of them) completed with random antibodies, and is evaluated at once.
    pub fn new(
        objective: Arc<Objective>,
        bounds: Bounds,
        config: ImmuneConfig,
        seeds: &[OperatingPoint],
    ) -> Result<Self, OptimiserError> {
        bounds.validate()?;
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let mut points: Vec<OperatingPoint> = seeds
            .iter()
            .take(config.population)
            .map(|p| bounds.clamp(p))
            .collect();
        while points.len() < config.population {
            points.push(random_point(&bounds, &mut rng));
        }
        let figures = candidate_figures(&objective, &config);
        let population = evaluate_all(&objective, &points, figures);
        let best = best_of(&population);
        let mut optimiser = Self {
            objective,
            bounds,
            config,
            rng,
            evaluations: population.len() as u64,
            population,
            best,
            best_complete: OnceLock::new(),
            trace: Vec::with_capacity(config.generations + 1),
            generation: 0,
            stale_generations: 0,
            best_limit: None,
        };
        optimiser.record();
        Ok(optimiser)
    }

    fn record(&mut self) -> GenerationTrace {
        let mean_affinity =
            self.population.iter().map(|e| e.affinity).sum::<f64>() / self.population.len() as f64;
        let trace = GenerationTrace {
            generation: self.generation,
            best: self.best,
            mean_affinity,
            evaluations: self.evaluations,
        };
        self.trace.push(trace);
        trace
    }

    /// Concentration of each antibody: the share of the population within the similarity
    /// threshold of it (itself included), in normalised coordinates.
    fn concentrations(&self) -> Vec<f64> {
        let unit: Vec<_> = self
            .population
            .iter()
            .map(|e| self.bounds.to_unit(&e.point))
            .collect();
        let n = unit.len() as f64;
        unit.iter()
            .map(|a| {
                unit.iter()
                    .filter(|b| (*a - *b).norm() < self.config.similarity_threshold)
                    .count() as f64
                    / n
            })
            .collect()
    }

    /// Runs one generation and returns its summary.
    pub fn step(&mut self) -> GenerationTrace {
        self.generation += 1;
        let g = self.generation as f64;
        let cfg = self.config;

        // Select by stimulation α·aff − β·den, best first (stable: ties keep their order).
        let den = self.concentrations();
        let mut order: Vec<usize> = (0..self.population.len()).collect();
        let stimulation = |i: usize| {
            let s = cfg.alpha * self.population[i].affinity - cfg.beta * den[i];
            // A NaN (from a non-finite run) would sort first under total_cmp: last instead.
            if s.is_nan() {
                f64::NEG_INFINITY
            } else {
                s
            }
        };
        order.sort_by(|&a, &b| stimulation(b).total_cmp(&stimulation(a)));
        let parents: Vec<Evaluation> = order
            .iter()
            .take(cfg.selected())
            .map(|&i| self.population[i])
            .collect();

        // Clone and mutate (all random draws here, in order), then refresh the rest.
        let ranges = self.bounds.ranges();
        let mut candidates: Vec<OperatingPoint> = Vec::new();
        // A mutant survives only if it beats its parent: its run may stop once it cannot.
        let mut thresholds: Vec<f64> = Vec::new();
        let mut families: Vec<Vec<Option<usize>>> = Vec::with_capacity(parents.len());
        for parent in &parents {
            let mut family = Vec::with_capacity(cfg.clones);
            family.push(None); // the first clone is the parent itself: no new evaluation
            for _ in 1..cfg.clones {
                let mut x = coordinates(&parent.point);
                let mut mutated = false;
                for (xj, r) in x.iter_mut().zip(ranges) {
                    if self.rng.gen::<f64>() < cfg.mutation_probability {
                        // A fixed coordinate (min = max) cannot move: the same random draws,
                        // but no new evaluation for a clone that only "mutated" there.
                        mutated |= r.width() > 0.0;
                        let delta = r.width() / g;
                        *xj += (self.rng.gen::<f64>() - 0.5) * delta;
                        if *xj < r.min || *xj > r.max {
                            *xj = r.min + self.rng.gen::<f64>() * r.width();
                        }
                    }
                }
                if mutated {
                    family.push(Some(candidates.len()));
                    candidates.push(point(x));
                    thresholds.push(if cfg.abandon_losing_mutants {
                        parent.objective
                    } else {
                        f64::INFINITY
                    });
                } else {
                    // An unmutated clone equals its parent: reuse its evaluation (exact).
                    family.push(None);
                }
            }
            families.push(family);
        }
        let refresh = cfg.population - parents.len();
        let first_random = candidates.len();
        for _ in 0..refresh {
            candidates.push(random_point(&self.bounds, &mut self.rng));
            thresholds.push(f64::INFINITY); // refreshers join the population whatever they score
        }

        let figures = candidate_figures(&self.objective, &cfg);
        let evaluated = evaluate_below(&self.objective, &candidates, &thresholds, figures);
        self.evaluations += evaluated.len() as u64;

        // Clone suppression: the best of each family survives.
        let mut next = Vec::with_capacity(cfg.population);
        for (parent, family) in parents.iter().zip(&families) {
            let mut winner = *parent;
            for e in family.iter().flatten().map(|&i| &evaluated[i]) {
                if better(e, &winner) {
                    winner = *e;
                }
            }
            next.push(winner);
        }
        next.extend_from_slice(&evaluated[first_random..]);
        self.population = next;

        let generation_best = best_of(&self.population);
        if better(&generation_best, &self.best) {
            self.set_best(generation_best);
            self.stale_generations = 0;
        } else {
            self.stale_generations += 1;
        }
        self.record()
    }

    /// Why the run is over, if it is: all generations done, or converged.
    pub fn is_done(&self) -> Option<StopReason> {
        let patience = self.convergence_patience();
        if self.generation >= self.config.generations {
            Some(StopReason::Generations)
        } else if patience > 0 && self.stale_generations >= patience {
            Some(StopReason::Converged)
        } else {
            None
        }
    }

    /// Generations without improvement after which the run has converged (0 = never):
    /// `convergence_generations`, else on a counted field `counted_convergence_generations`.
    pub fn convergence_patience(&self) -> usize {
        if self.config.convergence_generations > 0 {
            self.config.convergence_generations
        } else if self.objective.road.count > 0 {
            self.config.counted_convergence_generations
        } else {
            0
        }
    }

    /// Steps until done, or until `keep_going` (called after each generation) says stop.
    pub fn run(&mut self, mut keep_going: impl FnMut(&GenerationTrace) -> bool) -> StopReason {
        loop {
            if let Some(reason) = self.is_done() {
                return reason;
            }
            let trace = self.step();
            if !keep_going(&trace) {
                return self.is_done().unwrap_or(StopReason::Stopped);
            }
        }
    }

    /// Continues the same population on another objective (an updated road estimate): the
    /// population is re-evaluated, the best-ever restarts from it, the generation count and
    /// the mutation neighbourhood go on.
    pub fn retarget(&mut self, objective: Arc<Objective>) {
        self.objective = objective;
        let points: Vec<OperatingPoint> = self.population.iter().map(|e| e.point).collect();
        let figures = candidate_figures(&self.objective, &self.config);
        self.population = evaluate_all(&self.objective, &points, figures);
        self.evaluations += points.len() as u64;
        self.set_best(best_of(&self.population));
        self.stale_generations = 0;
        self.best_limit = None;
    }

    /// Allows `more` generations beyond the configured G (to keep refining a warm run).
    pub fn extend_generations(&mut self, more: usize) {
        self.config.generations = self.generation + more;
    }

    /// Finds what limits the best point (`Objective::limited_by`: one more simulation) unless
    /// it is known for this point already. CPU work: call it where the optimisation runs.
    pub fn update_best_limited_by(&mut self) {
        let point = self.best.point;
        if self.best_limit.map(|(p, _)| p) != Some(point) {
            let best = *self.best();
            self.best_limit = self
                .objective
                .limited_by(&best)
                .ok()
                .map(|limit| (point, limit));
        }
    }

    /// What limits the best point, if [`Self::update_best_limited_by`] found it for this point.
    pub fn best_limited_by(&self) -> Option<LimitedBy> {
        self.best_limit
            .filter(|(p, _)| *p == self.best.point)
            .map(|(_, limit)| limit)
    }

    /// The best antibody ever seen, with every figure (evaluated again on the first call
    /// after the best changed, if the search skipped some: one simulation).
    pub fn best(&self) -> &Evaluation {
        self.best_complete
            .get_or_init(|| with_every_figure(&self.objective, self.best))
    }

    /// A new best antibody; its complete figures are evaluated when first asked for.
    fn set_best(&mut self, best: Evaluation) {
        self.best = best;
        self.best_complete = OnceLock::new();
    }

    /// One summary per generation, the initial population first.
    pub fn trace(&self) -> &[GenerationTrace] {
        &self.trace
    }

    /// The current population's points.
    pub fn population(&self) -> Vec<OperatingPoint> {
        self.population.iter().map(|e| e.point).collect()
    }

    /// Generations run so far.
    pub fn generation(&self) -> usize {
        self.generation
    }

    /// Objective evaluations so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// The objective being optimised.
    pub fn objective(&self) -> &Arc<Objective> {
        &self.objective
    }

    /// The settings.
    pub fn config(&self) -> &ImmuneConfig {
        &self.config
    }
}

/// A point drawn uniformly inside the bounds.
fn random_point(bounds: &Bounds, rng: &mut ChaCha8Rng) -> OperatingPoint {
    let r = bounds.ranges();
    point([0, 1, 2].map(|i| r[i].min + rng.gen::<f64>() * r[i].width()))
}

/// Evaluates every point, results in input order, all at once in the batch path's lanes
/// and threads (`model::batch`). A point's run is abandoned once it provably scores worse
/// than its threshold (it could not survive selection); it then counts as the worst. Each
/// lane's result depends only on its own point and threshold, so neither the batching nor
/// the thread count changes any result.
fn evaluate_below(
    objective: &Objective,
    points: &[OperatingPoint],
    thresholds: &[f64],
    figures: Figures,
) -> Vec<Evaluation> {
    objective
        .evaluate_many_below(points, thresholds, figures)
        .into_iter()
        .zip(points)
        .map(|(e, p)| e.ok().flatten().unwrap_or_else(|| worst(*p)))
        .collect()
}

/// Evaluates every point to the end (see [`evaluate_below`]).
fn evaluate_all(
    objective: &Objective,
    points: &[OperatingPoint],
    figures: Figures,
) -> Vec<Evaluation> {
    evaluate_below(
        objective,
        points,
        &vec![f64::INFINITY; points.len()],
        figures,
    )
}

/// The figures each candidate's run computes (see [`ImmuneConfig::skip_unread_figures`]).
fn candidate_figures(objective: &Objective, config: &ImmuneConfig) -> Figures {
    if config.skip_unread_figures {
        objective.config.mode.search_figures()
    } else {
        Figures::Comfort
    }
}

/// `e` with every figure: evaluated again if its run skipped some. The batch lane's result
/// depends on its point alone and the skipped figures feed nothing else, so the rms
/// metrics, F and the objective come out the same as in `e`; only the figures are added.
/// One more batch run for each best point asked for ([`ImmuneOptimiser::best`]).
fn with_every_figure(objective: &Objective, e: Evaluation) -> Evaluation {
    if e.figures == Figures::Comfort {
        return e;
    }
    match objective.evaluate_many(&[e.point]).pop() {
        Some(Ok(full)) => full,
        // The point was simulated a moment ago, so this cannot fail; keep what is known.
        _ => e,
    }
}

/// The best of a non-empty population (the first of equals).
fn best_of(population: &[Evaluation]) -> Evaluation {
    let mut best = population[0];
    for e in &population[1..] {
        if better(e, &best) {
            best = *e;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(objective: f64) -> Evaluation {
        Evaluation {
            point: OperatingPoint::paper_reference(),
            metrics: Metrics::default(),
            objective,
            affinity: 1.0 / objective,
            paper_objective: objective,
            violation: 0.0,
            feasible: true,
            figures: Figures::Comfort,
        }
    }

    #[test]
    fn non_finite_objectives_never_win() {
        assert!(!better(&eval(f64::NAN), &eval(2.0)));
        assert!(better(&eval(2.0), &eval(f64::NAN)));
        assert!(better(&eval(2.0), &eval(f64::INFINITY)));
        assert!(better(&eval(0.5), &eval(2.0)));
        let best = best_of(&[eval(f64::NAN), eval(3.0), eval(f64::INFINITY), eval(1.5)]);
        assert_eq!(best.objective, 1.5);
        // All non-finite: the first stays (the advisor rejects it as non-finite).
        assert!(best_of(&[eval(f64::NAN), eval(f64::NAN)])
            .objective
            .is_nan());
    }
}
