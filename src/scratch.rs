//! Small working buffers on the stack. The hot loops (a B-spline point per sample of
//! every particle, a polygon's corners per probe of every check) need a handful of
//! values at a time, hundreds of thousands of times a plan; a heap allocation each
//! time showed in the profile (malloc and free, 3 % of a Rainier plan).

/// Run `f` on `n` copies of `fill`, held on the stack when `n` is at most 16.
pub(crate) fn with_scratch<T: Copy, R>(n: usize, fill: T, f: impl FnOnce(&mut [T]) -> R) -> R {
    const ON_STACK: usize = 16;
    if n <= ON_STACK {
        let mut stack = [fill; ON_STACK];
        f(&mut stack[..n])
    } else {
        f(&mut vec![fill; n])
    }
}

#[cfg(test)]
mod tests {
    use super::with_scratch;

    #[test]
    fn the_buffer_has_the_length_asked_on_the_stack_and_off_it() {
        for n in [0, 1, 16, 17, 100] {
            let got = with_scratch(n, 7u8, |b| {
                b[n.saturating_sub(1)..].fill(9);
                (b.len(), b.iter().filter(|&&v| v == 7).count())
            });
            assert_eq!(got, (n, n.saturating_sub(1)));
        }
    }
}
