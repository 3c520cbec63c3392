//! A search of `bsmc_sim::Tuner` on this process's threads: each batch in
//! parallel (rayon), stopped between evaluations by an interrupt (`bsmc
//! tune` and the tuned comparison of `bsmc reproduce`).

use bsmc_sim::{evaluate, Candidate, Evaluation, Tuner};
use rayon::prelude::*;

/// One batch in parallel on `pool`, in candidate order; `None` once an
/// interrupt arrives (the batch is dropped).
pub fn evaluate_batch(
    pool: &rayon::ThreadPool,
    t: &Tuner,
    batch: &[Candidate],
) -> Option<Vec<Evaluation>> {
    let (base, preset, screen) = (t.base(), t.spec().preset, &t.spec().screen);
    pool.install(|| {
        batch
            .par_iter()
            .map(|c| {
                if crate::interrupt::requested() {
                    None
                } else {
                    Some(evaluate(base, preset, c, screen))
                }
            })
            .collect::<Option<Vec<_>>>()
    })
    .filter(|_| !crate::interrupt::requested())
}

/// Runs the search to its end on `pool`, calling `progress` with the
/// number of evaluations of each batch told; `false` if an interrupt
/// stopped it (the best so far is kept).
pub fn run(
    tuner: &mut Tuner,
    pool: &rayon::ThreadPool,
    mut progress: impl FnMut(usize),
) -> Result<bool, String> {
    tuner.run_with(|t, batch| {
        let evals = evaluate_batch(pool, t, batch)?;
        progress(evals.len());
        Some(evals)
    })
}
