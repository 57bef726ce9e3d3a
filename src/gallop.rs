//! Galloping search: the farthest index a monotone test still accepts. The planner's
//! line-of-sight shortcut and the waypoint step both walk a dense curve this way, asking
//! "can a straight leg reach point j?" for as few j as possible.

/// The largest `j` in `first..=last` with `ok(j)`, when `ok` holds up to some index and
/// fails after it; `first` is taken as reachable without asking. Doubles the step from
/// `first` until a test fails, then bisects between the last pass and that failure, so
/// a reach of `n` points costs about `2 log2 n` tests.
pub fn farthest(first: usize, last: usize, mut ok: impl FnMut(usize) -> bool) -> usize {
    let mut good = first;
    let mut step = 1;
    let mut bad = None;
    while good < last {
        let j = (good + step).min(last);
        if ok(j) {
            good = j;
            step *= 2;
        } else {
            bad = Some(j);
            break;
        }
    }
    if let Some(mut hi) = bad {
        while hi - good > 1 {
            let mid = (good + hi) / 2;
            if ok(mid) {
                good = mid;
            } else {
                hi = mid;
            }
        }
    }
    good
}

#[cfg(test)]
mod tests {
    use super::farthest;

    #[test]
    fn finds_the_threshold_with_few_tests() {
        for limit in 3..200usize {
            let mut asked = 0;
            let got = farthest(3, 199, |j| {
                asked += 1;
                j <= limit
            });
            assert_eq!(got, limit);
            assert!(asked <= 2 * 8 + 2, "{asked} tests for a reach to {limit}");
        }
        // Everything reachable: the last index; nothing beyond `first`: `first`.
        assert_eq!(farthest(0, 10, |_| true), 10);
        assert_eq!(farthest(4, 10, |_| false), 4);
        assert_eq!(farthest(5, 5, |_| panic!("no test needed")), 5);
    }
}
