//! Where a spinner stands in its core's round, and when it should move.
//!
//! Spinners pinned to one core at one SCHED_FIFO priority take turns in a fixed cyclic order: a
//! `sched_yield` puts the yielder at the tail of its priority's run queue, so yields alone never
//! change the order. Only a wake-up does: a task that sleeps is queued again just before the task
//! running when it wakes. For a chain A -> B -> C on one core the order A, B, C costs one turn per
//! hop (each stage runs right after its upstream published); the reverse, A, C, B, costs two (the
//! sample waits out the other stage's empty turn), and that is the order a chain started by
//! notifications settles in, since a stage woken by its upstream lands just before it.
//!
//! A spinner can tell which it has from its own clock. One turn late, its input's newest sample
//! was published during the turn just before its own: it waited about one context switch, a small
//! part of the spinner's round (the time from one of its polls to the next). Two turns late, it
//! waited out a whole other turn as well: more than half the round. An input from another core
//! arrives at any moment of the round, late by that measure about half the time, so only an input
//! late almost always calls for a move. The move is a short sleep; where it lands is the
//! scheduler's (before whichever stage runs when it wakes), so it is judged again afterwards, and
//! a spinner whose moves keep failing (a scheduler without FIFO round robin, a lone spinner) waits
//! ever longer before trying again.

/// Samples of one input judged together.
const BASE_WINDOW: u32 = 48;
/// At least this share of a window's samples late (per mille) is "almost always".
const LATE_PER_MILLE: u32 = 800;
/// A failing spinner waits at most this many windows between moves (about 2 s at 1 kHz): a move
/// costs one sample 30 us, and a chain left two turns per hop costs every sample.
const MAX_BACKOFF: u32 = 32;

/// One input's samples in the current window.
#[derive(Debug, Clone, Copy, Default)]
struct Window {
    seen: u32,
    late: u32,
}

/// A spinner's judgement of its place in the round, fed one observation per input dispatched.
#[derive(Debug)]
pub(super) struct TurnOrder {
    inputs: Vec<Window>,
    /// Samples per window: [`BASE_WINDOW`] plus a per-process offset, so that two spinners of one
    /// chain, both late after one bad start, do not judge and move in the same loop every time.
    window: u32,
    /// Windows to let pass before the next move (1 until a move has failed).
    backoff: u32,
    /// Whole windows still to wait.
    waiting: u32,
    /// A move was made and its result not yet judged.
    moved: bool,
}

impl TurnOrder {
    /// `inputs`: how many the spinner polls; `jitter`: any per-process number (its pid).
    pub(super) fn new(inputs: usize, jitter: u32) -> Self {
        Self {
            inputs: vec![Window::default(); inputs],
            window: BASE_WINDOW + jitter % 32,
            backoff: 1,
            waiting: 0,
            moved: false,
        }
    }

    /// Input `i` had data: its newest sample waited `waited_ns` from publication to this poll, and
    /// this poll came `round_ns` after the spinner's previous one. `true`: move now.
    pub(super) fn observe(&mut self, i: usize, waited_ns: u64, round_ns: u64) -> bool {
        let Some(w) = self.inputs.get_mut(i) else {
            return false;
        };
        w.seen += 1;
        if waited_ns.saturating_mul(2) > round_ns {
            w.late += 1;
        }
        if w.seen < self.window {
            return false;
        }
        let late = w.late * 1000 >= w.seen * LATE_PER_MILLE;
        *w = Window::default();
        if !late {
            if self.moved {
                self.moved = false;
                self.backoff = 1;
            }
            return false;
        }
        if self.moved {
            // The last move did not help: wait longer before the next.
            self.backoff = (self.backoff * 2).min(MAX_BACKOFF);
            self.waiting = self.backoff;
            self.moved = false;
        }
        if self.waiting > 0 {
            self.waiting -= 1;
            return false;
        }
        self.inputs.iter_mut().for_each(|w| *w = Window::default());
        self.moved = true;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feed `n` samples of input `i`, each having waited `waited` of a round of `round`; how many
    /// moves were asked for.
    fn feed(t: &mut TurnOrder, i: usize, n: u32, waited: u64, round: u64) -> u32 {
        (0..n).filter(|_| t.observe(i, waited, round)).count() as u32
    }

    #[test]
    fn a_spinner_one_turn_after_its_upstream_stays() {
        let mut t = TurnOrder::new(1, 0);
        // One switch (3 us) of a three-stage round (9 us).
        assert_eq!(feed(&mut t, 0, 10 * BASE_WINDOW, 3_000, 9_000), 0);
    }

    #[test]
    fn a_spinner_two_turns_after_its_upstream_moves_once_per_window() {
        let mut t = TurnOrder::new(1, 0);
        assert_eq!(feed(&mut t, 0, BASE_WINDOW - 1, 6_000, 9_000), 0);
        assert!(t.observe(0, 6_000, 9_000));
    }

    #[test]
    fn an_input_from_another_core_late_half_the_time_moves_nothing() {
        let mut t = TurnOrder::new(2, 7);
        let moves: u32 = (0..20 * BASE_WINDOW)
            .map(|k| u32::from(t.observe(0, if k % 2 == 0 { 1_000 } else { 8_000 }, 9_000)))
            .sum();
        assert_eq!(moves, 0);
    }

    #[test]
    fn a_successful_move_ends_the_moving_and_a_failing_one_backs_off() {
        let window = BASE_WINDOW + 5;
        let mut t = TurnOrder::new(1, 5);
        assert_eq!(feed(&mut t, 0, window, 6_000, 9_000), 1);
        // The move helped: on time from now on, no further move.
        assert_eq!(feed(&mut t, 0, 5 * window, 3_000, 9_000), 0);

        // Late again, for good: moves come ever further apart (1, 2, 4, ... windows between, up
        // to MAX_BACKOFF).
        let mut moves_at = Vec::new();
        for k in 0..200 * window {
            if t.observe(0, 6_000, 9_000) {
                moves_at.push(k / window);
            }
        }
        let gaps: Vec<u32> = moves_at.windows(2).map(|w| w[1] - w[0]).collect();
        assert_eq!(moves_at[0], 0);
        assert_eq!(gaps[..6], [3, 5, 9, 17, 33, 33]);
    }

    #[test]
    fn an_input_index_beyond_the_list_is_ignored() {
        let mut t = TurnOrder::new(1, 0);
        assert_eq!(feed(&mut t, 3, 10 * BASE_WINDOW, 6_000, 9_000), 0);
    }
}
