//! A step's output buffers, as the engine keeps them: every output's values one after the
//! other in one buffer ([`Outputs`]), so a step's outputs are checked and committed to the pool
//! in one pass and one copy where they lie next to each other there, not one buffer at a time.
//! [`OutputBuffers`] is what a step needs of its buffers: where each output's values are. One
//! buffer per output (`[Vec<f64>]`, as tests and the plant's own instance use) has it too.

/// Where a step writes output `i`: a pointer to its values and how many there are. The
/// pointers are valid while the buffers are borrowed for the step.
pub trait OutputBuffers {
    /// How many outputs there are.
    fn count(&self) -> usize;
    /// Output `i`'s values, to be written through for one call.
    fn place(&mut self, i: usize) -> (*mut f64, usize);
}

impl OutputBuffers for [Vec<f64>] {
    fn count(&self) -> usize {
        self.len()
    }
    fn place(&mut self, i: usize) -> (*mut f64, usize) {
        let buf = &mut self[i];
        (buf.as_mut_ptr(), buf.len())
    }
}

impl OutputBuffers for Vec<Vec<f64>> {
    fn count(&self) -> usize {
        self.len()
    }
    fn place(&mut self, i: usize) -> (*mut f64, usize) {
        self.as_mut_slice().place(i)
    }
}

/// Output buffers in one allocation: output `i` is `values[ends[i - 1]..ends[i]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    values: Vec<f64>,
    ends: Vec<usize>,
}

impl Outputs {
    /// Buffers holding `values`, output by output.
    pub fn from_values<'a>(values: impl IntoIterator<Item = &'a [f64]>) -> Outputs {
        let mut outputs = Outputs { values: Vec::new(), ends: Vec::new() };
        for v in values {
            outputs.values.extend_from_slice(v);
            outputs.ends.push(outputs.values.len());
        }
        outputs
    }

    /// Zeroed buffers of the lengths given.
    pub fn zeros(lens: impl IntoIterator<Item = usize>) -> Outputs {
        let ends: Vec<usize> = lens
            .into_iter()
            .scan(0, |end, len| {
                *end += len;
                Some(*end)
            })
            .collect();
        Outputs { values: vec![0.0; ends.last().copied().unwrap_or(0)], ends }
    }

    /// Zeroed buffers for outputs of these shapes (an instance's [`crate::act::Act::output_shapes`]).
    pub fn for_shapes(shapes: &[multicon_sdk::Shape]) -> Outputs {
        Outputs::zeros(shapes.iter().map(|s| s.len()))
    }

    pub fn len(&self) -> usize {
        self.ends.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    fn range(&self, i: usize) -> std::ops::Range<usize> {
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        start..self.ends[i]
    }

    /// Output `i`'s values.
    pub fn get(&self, i: usize) -> &[f64] {
        &self.values[self.range(i)]
    }

    pub fn get_mut(&mut self, i: usize) -> &mut [f64] {
        let range = self.range(i);
        &mut self.values[range]
    }

    /// Every output's values, one after the other.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Each output's values in turn.
    pub fn iter(&self) -> impl Iterator<Item = &[f64]> {
        (0..self.len()).map(|i| self.get(i))
    }
}

impl OutputBuffers for Outputs {
    fn count(&self) -> usize {
        self.len()
    }
    fn place(&mut self, i: usize) -> (*mut f64, usize) {
        let range = self.range(i);
        // `wrapping_add` stays in the buffer: `range` is inside it.
        (self.values.as_mut_ptr().wrapping_add(range.start), range.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_lie_one_after_the_other() {
        let mut o = Outputs::from_values([&[1.0][..], &[2.0, 3.0], &[], &[4.0]]);
        assert_eq!(o.len(), 4);
        assert_eq!(o.values(), &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(o.get(1), &[2.0, 3.0]);
        assert!(o.get(2).is_empty());
        o.get_mut(3)[0] = 5.0;
        assert_eq!(o.iter().collect::<Vec<_>>(), vec![&[1.0][..], &[2.0, 3.0], &[], &[5.0]]);
        let (ptr, len) = o.place(1);
        assert_eq!((ptr as *const f64, len), (o.values()[1..].as_ptr(), 2));
        assert_eq!(Outputs::zeros([1, 0, 2]), Outputs::from_values([&[0.0][..], &[], &[0.0, 0.0]]));
        let shapes = [multicon_sdk::Shape::scalar(), multicon_sdk::Shape::vector(3)];
        assert_eq!(Outputs::for_shapes(&shapes), Outputs::zeros([1, 3]));
    }
}
