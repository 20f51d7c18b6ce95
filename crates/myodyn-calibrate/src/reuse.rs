//! What calibration keeps between candidates, so that a candidate recomputes only what it
//! changes (docs/calibration.md, "Reuse"):
//!
//! - a muscle's outputs (force at unit gain and normalised fibre length per frame, every
//!   calibration trial), keyed by the values of the calibrated parameters that apply to that
//!   muscle — everything else about the muscle is fixed during a calibration, so equal values
//!   give the same outputs bit for bit;
//! - the activation dynamics' response to each excitation, keyed by the parameters that change
//!   the dynamics (time constants, C1, C2): the delay and the shape factor are applied when the
//!   response is read, so candidates that change only those (and the muscle parameters)
//!   integrate nothing. Muscles with the same excitation and dynamics share one response.

use myodyn_activation::DynamicsResponse;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// Per calibration trial: (force at unit gain (N), normalised fibre length) per frame.
pub type MuscleRun = Vec<(Vec<f64>, Vec<f64>)>;

/// Outputs kept per muscle at most (oldest dropped first): enough for a differential-evolution
/// population, whose members the next trial vectors inherit coordinates from.
fn capacity(population: usize, frames: usize, muscles: usize) -> usize {
    // At most ~256 MB of kept outputs whatever the trial lengths.
    let bytes_per_entry = 16 * frames.max(1);
    let budget = (256 << 20) / (bytes_per_entry * muscles.max(1));
    (2 * population).clamp(4, budget.max(4))
}

/// (response group, bits of the dynamics' variables).
type ResponseKey = (usize, Vec<u64>);

/// Bytes of activation responses kept at most: a response holds every internal step (20 per
/// sample at 100 Hz), so an unbounded cache of a calibration of time constants grew to 11 GB.
const RESPONSE_BUDGET_BYTES: usize = 256 << 20;

/// Responses kept, oldest first, and their size.
#[derive(Default)]
struct KeptResponses {
    responses: HashMap<ResponseKey, Arc<Vec<DynamicsResponse>>>,
    order: VecDeque<ResponseKey>,
    bytes: usize,
}

fn bytes_of(responses: &[DynamicsResponse]) -> usize {
    responses.iter().map(|r| 8 * r.internal_steps()).sum()
}

#[derive(Default)]
struct Kept {
    runs: HashMap<Vec<u64>, Arc<MuscleRun>>,
    order: VecDeque<Vec<u64>>,
}

/// The outputs and responses kept between candidates, with counts of what was reused.
pub struct Reuse {
    /// Per muscle: the variables (indices into θ) that apply to it.
    muscle_variables: Vec<Vec<usize>>,
    /// Per muscle: the variables that change its dynamics' response.
    response_variables: Vec<Vec<usize>>,
    /// Per muscle: the first muscle with the same excitations, base dynamics and response
    /// variables (whose response it shares).
    response_group: Vec<usize>,
    responses: Mutex<KeptResponses>,
    outputs: Vec<Mutex<Kept>>,
    capacity: usize,
    /// False: every request is computed (the CEINMS-style baseline of the benchmark).
    enabled: bool,
    /// Muscle runs served from what was kept.
    pub reused: AtomicUsize,
    /// Muscle runs computed.
    pub computed: AtomicUsize,
}

fn key(theta: &[f64], variables: &[usize]) -> Vec<u64> {
    variables.iter().map(|&k| theta[k].to_bits()).collect()
}

impl Reuse {
    /// `muscle_variables[i]`, `response_variables[i]`: see the fields; `same_response(i, j)`:
    /// whether muscles i and j have the same excitations and base dynamics.
    pub fn new(
        muscle_variables: Vec<Vec<usize>>,
        response_variables: Vec<Vec<usize>>,
        same_response: impl Fn(usize, usize) -> bool,
        population: usize,
        frames: usize,
    ) -> Reuse {
        let n = muscle_variables.len();
        let response_group = (0..n)
            .map(|i| {
                (0..i)
                    .find(|&j| {
                        response_variables[j] == response_variables[i] && same_response(i, j)
                    })
                    .unwrap_or(i)
            })
            .collect();
        Reuse {
            outputs: (0..n).map(|_| Mutex::new(Kept::default())).collect(),
            capacity: capacity(population, frames, n),
            enabled: true,
            muscle_variables,
            response_variables,
            response_group,
            responses: Mutex::new(KeptResponses::default()),
            reused: AtomicUsize::new(0),
            computed: AtomicUsize::new(0),
        }
    }

    /// The same, keeping nothing: every request is computed.
    pub fn disabled(mut self) -> Reuse {
        self.enabled = false;
        self
    }

    /// Muscle `i`'s outputs at `theta`: kept ones, or `compute`'s (then kept).
    pub fn outputs<E>(
        &self,
        i: usize,
        theta: &[f64],
        compute: impl FnOnce() -> Result<MuscleRun, E>,
    ) -> Result<Arc<MuscleRun>, E> {
        if !self.enabled {
            self.computed.fetch_add(1, Ordering::Relaxed);
            return compute().map(Arc::new);
        }
        let key = key(theta, &self.muscle_variables[i]);
        if let Some(run) = self.outputs[i].lock().expect("not poisoned").runs.get(&key) {
            self.reused.fetch_add(1, Ordering::Relaxed);
            return Ok(run.clone());
        }
        let run = Arc::new(compute()?);
        self.computed.fetch_add(1, Ordering::Relaxed);
        let mut kept = self.outputs[i].lock().expect("not poisoned");
        if kept.runs.insert(key.clone(), run.clone()).is_none() {
            kept.order.push_back(key);
            while kept.order.len() > self.capacity {
                let oldest = kept.order.pop_front().expect("non-empty");
                kept.runs.remove(&oldest);
            }
        }
        Ok(run)
    }

    /// Whether muscle `i`'s outputs at `theta` are kept (then it needs no response).
    pub fn has_outputs(&self, i: usize, theta: &[f64]) -> bool {
        self.enabled
            && self.outputs[i]
                .lock()
                .expect("not poisoned")
                .runs
                .contains_key(&key(theta, &self.muscle_variables[i]))
    }

    fn response_key(&self, i: usize, theta: &[f64]) -> ResponseKey {
        (
            self.response_group[i],
            key(theta, &self.response_variables[i]),
        )
    }

    /// Whether muscle `i`'s responses at `theta` are kept.
    pub fn has_responses(&self, i: usize, theta: &[f64]) -> bool {
        self.enabled
            && self
                .responses
                .lock()
                .expect("not poisoned")
                .responses
                .contains_key(&self.response_key(i, theta))
    }

    /// The first muscle whose response muscle `i` shares (itself if none).
    pub fn response_group(&self, i: usize) -> usize {
        self.response_group[i]
    }

    /// Muscle `i`'s dynamics responses (one per calibration trial) at `theta`.
    pub fn responses<E>(
        &self,
        i: usize,
        theta: &[f64],
        compute: impl FnOnce() -> Result<Arc<Vec<DynamicsResponse>>, E>,
    ) -> Result<Arc<Vec<DynamicsResponse>>, E> {
        if !self.enabled {
            return compute();
        }
        let key = self.response_key(i, theta);
        if let Some(r) = self
            .responses
            .lock()
            .expect("not poisoned")
            .responses
            .get(&key)
        {
            return Ok(r.clone());
        }
        let r = compute()?;
        let mut kept = self.responses.lock().expect("not poisoned");
        if kept.responses.insert(key.clone(), r.clone()).is_none() {
            kept.order.push_back(key);
            kept.bytes += bytes_of(&r);
            // The oldest go first once over budget, but one candidate's responses (one per
            // muscle) always stay.
            while kept.bytes > RESPONSE_BUDGET_BYTES && kept.order.len() > self.outputs.len() {
                let oldest = kept.order.pop_front().expect("non-empty");
                if let Some(gone) = kept.responses.remove(&oldest) {
                    kept.bytes -= bytes_of(&gone);
                }
            }
        }
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use myodyn_activation::Activation;

    /// A calibration of time constants asks for a new response every candidate: what is kept
    /// stays within the budget (oldest dropped first), one candidate's responses always stay,
    /// and a kept response is served again without computing.
    #[test]
    fn kept_responses_stay_within_their_budget() {
        let excitation: Vec<f64> = (0..10_000)
            .map(|i| 0.5 + 0.4 * (i as f64 * 0.01).sin())
            .collect();
        let response = Activation::default().respond(&excitation, 100.0).unwrap();
        let size = 8 * response.internal_steps();
        assert!(size > 1 << 20, "a response of {size} bytes");
        let reuse = Reuse::new(
            vec![vec![0], vec![0]],
            vec![vec![0], vec![0]],
            |_, _| false,
            60,
            10_000,
        );
        let candidates = 2 * RESPONSE_BUDGET_BYTES / size;
        for c in 0..candidates {
            for muscle in 0..2 {
                let theta = [0.01 + c as f64 * 1e-6];
                reuse
                    .responses(muscle, &theta, || {
                        Ok::<_, ()>(Arc::new(vec![response.clone()]))
                    })
                    .unwrap();
            }
            let kept = reuse.responses.lock().unwrap();
            assert!(
                kept.bytes <= RESPONSE_BUDGET_BYTES.max(2 * size),
                "{} bytes",
                kept.bytes
            );
            assert!(kept.order.len() >= 2.min(2 * (c + 1)));
        }
        // The last candidate's responses are still kept: asked again, nothing is computed.
        let last = [0.01 + (candidates - 1) as f64 * 1e-6];
        for muscle in 0..2 {
            reuse
                .responses(
                    muscle,
                    &last,
                    || -> Result<Arc<Vec<DynamicsResponse>>, ()> {
                        panic!("muscle {muscle}: recomputed a kept response")
                    },
                )
                .unwrap();
        }
    }
}
