//! A fixed-capacity delay line: the value pushed `d` calls ago.

/// A delay of `d` samples over a ring buffer of `d + 1` slots, allocated once by
/// [`DelayLine::new`].
///
/// Call contract: each [`DelayLine::push`]`(v)` is one sample; it returns the value pushed `d`
/// calls earlier. Before `d` samples have been seen it returns the first value pushed (the
/// line starts full of it, as a sensor that has been reading a steady signal would). `push` never
/// allocates. [`DelayLine::reset`] empties the line (the next push fills it again).
#[derive(Debug, Clone, PartialEq)]
pub struct DelayLine {
    buf: Vec<f64>,
    head: usize,
    primed: bool,
}

impl DelayLine {
    /// A line of `delay` samples (`delay + 1` slots).
    #[must_use]
    pub fn new(delay: usize) -> Self {
        DelayLine {
            buf: vec![0.0; delay + 1],
            head: 0,
            primed: false,
        }
    }

    /// The delay `d`, in samples.
    #[must_use]
    pub fn delay(&self) -> usize {
        self.buf.len() - 1
    }

    /// Pushes `v` and returns the value pushed `d` calls ago.
    #[must_use]
    pub fn push(&mut self, v: f64) -> f64 {
        let len = self.buf.len();
        if !self.primed {
            self.buf.fill(v);
            self.primed = true;
        }
        self.head = (self.head + 1) % len;
        self.buf[self.head] = v;
        self.buf[(self.head + 1) % len]
    }

    /// Forgets every value.
    pub fn reset(&mut self) {
        self.primed = false;
        self.head = 0;
    }
}
