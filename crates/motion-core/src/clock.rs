//! Wall-clock timings for reports (`timings` of a solve, the discrete editor's milliseconds), and no
//! clock where the target has none: on `wasm32-unknown-unknown` `std::time::Instant::now` panics, so
//! there a [`Stopwatch`] reads 0 and the core runs the same otherwise. Timings never steer a result:
//! the same input gives the same output, with or without a clock.

/// Measures the milliseconds since it was started (0 on targets without a clock).
#[derive(Clone, Copy, Debug)]
pub struct Stopwatch {
    #[cfg(not(all(target_arch = "wasm32", target_os = "unknown")))]
    start: std::time::Instant,
}

impl Stopwatch {
    /// Starts measuring now.
    #[must_use]
    pub fn start() -> Self {
        Self {
            #[cfg(not(all(target_arch = "wasm32", target_os = "unknown")))]
            start: std::time::Instant::now(),
        }
    }

    /// Milliseconds since [`Stopwatch::start`].
    #[must_use]
    pub fn ms(&self) -> f64 {
        #[cfg(not(all(target_arch = "wasm32", target_os = "unknown")))]
        {
            self.start.elapsed().as_secs_f64() * 1e3
        }
        #[cfg(all(target_arch = "wasm32", target_os = "unknown"))]
        {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The core's editors can live in a game engine's shared resources (`Send + Sync`).
    #[test]
    fn the_editors_are_send_and_sync_and_a_stopwatch_counts_up() {
        fn shared<T: Send + Sync>() {}
        shared::<crate::solver::edit::PathEditor>();
        shared::<crate::scene::reconstruct::SceneEdit>();
        shared::<crate::scene::LoadedScene>();
        let w = Stopwatch::start();
        let a = w.ms();
        assert!(a >= 0.0 && w.ms() >= a);
    }
}
