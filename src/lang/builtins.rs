//! The built-in expression functions and the arithmetic of the binary operators: their
//! names, arities and the one evaluation of each. The interpreter calls [`apply`] and
//! [`arith`] at run time; the checker folds constants with the same two functions, so a
//! constant means the same in `fnt check` as in `fnt build` (`-1 % 3` is 2 in both).

use crate::ast::BinOp;

/// A built-in function.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Builtin {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Atan2,
    Sqrt,
    Abs,
    Min,
    Max,
    Floor,
    Ceil,
    Round,
    Clamp,
    Rand,
    Pow,
    Exp,
    Ln,
    Approx,
}

/// One built-in function as the language defines it.
#[derive(Debug, Clone, Copy)]
pub struct BuiltinSpec {
    /// The function.
    pub builtin: Builtin,
    /// Its name as written; a function may have several (`ln`, `log`).
    pub name: &'static str,
    /// Fewest arguments.
    pub min_args: usize,
    /// Most arguments, `None` for no limit.
    pub max_args: Option<usize>,
}

const fn spec(builtin: Builtin, name: &'static str, min_args: usize, max_args: Option<usize>) -> BuiltinSpec {
    BuiltinSpec { builtin, name, min_args, max_args }
}

/// Every built-in function by name. Trigonometry works in degrees.
pub const BUILTINS: &[BuiltinSpec] = &[
    spec(Builtin::Sin, "sin", 1, Some(1)),
    spec(Builtin::Cos, "cos", 1, Some(1)),
    spec(Builtin::Tan, "tan", 1, Some(1)),
    spec(Builtin::Asin, "asin", 1, Some(1)),
    spec(Builtin::Acos, "acos", 1, Some(1)),
    spec(Builtin::Atan, "atan", 1, Some(1)),
    spec(Builtin::Atan2, "atan2", 2, Some(2)),
    spec(Builtin::Sqrt, "sqrt", 1, Some(1)),
    spec(Builtin::Abs, "abs", 1, Some(1)),
    spec(Builtin::Min, "min", 2, None),
    spec(Builtin::Max, "max", 2, None),
    spec(Builtin::Floor, "floor", 1, Some(1)),
    spec(Builtin::Ceil, "ceil", 1, Some(1)),
    spec(Builtin::Round, "round", 1, Some(1)),
    spec(Builtin::Clamp, "clamp", 3, Some(3)),
    spec(Builtin::Rand, "rand", 0, Some(2)),
    spec(Builtin::Pow, "pow", 2, Some(2)),
    spec(Builtin::Exp, "exp", 1, Some(1)),
    spec(Builtin::Ln, "ln", 1, Some(1)),
    spec(Builtin::Ln, "log", 1, Some(1)),
    spec(Builtin::Approx, "approx", 3, Some(3)),
];

impl Builtin {
    /// The function called `name`, with its spec.
    pub fn from_name(name: &str) -> Option<&'static BuiltinSpec> {
        BUILTINS.iter().find(|s| s.name == name)
    }

    /// True if the value depends on nothing but the arguments: everything but `rand`.
    pub fn is_pure(self) -> bool {
        self != Builtin::Rand
    }
}

/// An argument outside a function's domain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Domain {
    /// `asin(x)` with |x| > 1.
    Asin,
    /// `acos(x)` with |x| > 1.
    Acos,
    /// `sqrt(x)` with x < 0.
    Sqrt,
    /// `ln(x)` with x ≤ 0.
    Ln,
}

impl Domain {
    /// What is undefined, for the message "… is not defined here".
    pub fn what(self) -> &'static str {
        match self {
            Domain::Asin => "asin",
            Domain::Acos => "acos",
            Domain::Sqrt => "the square root of a negative number",
            Domain::Ln => "the logarithm of a number ≤ 0",
        }
    }
}

/// The value of the pure built-in `f` at `x`. `x` has an allowed number of arguments
/// (the checker and the compiler see to that); `min` and `max` take any count ≥ 1.
/// `approx(a, b, tol)` is 1 when |a − b| ≤ tol, else 0: its caller makes it a boolean.
///
/// # Panics
/// On `rand`, which is not a function of its arguments, and on too few arguments.
#[inline]
pub fn apply(f: Builtin, x: &[f64]) -> Result<f64, Domain> {
    use Builtin::*;
    let domain = |ok: bool, d: Domain| if ok { Ok(()) } else { Err(d) };
    Ok(match f {
        Sin => x[0].to_radians().sin(),
        Cos => x[0].to_radians().cos(),
        Tan => x[0].to_radians().tan(),
        Asin => {
            domain((-1.0..=1.0).contains(&x[0]), Domain::Asin)?;
            x[0].asin().to_degrees()
        }
        Acos => {
            domain((-1.0..=1.0).contains(&x[0]), Domain::Acos)?;
            x[0].acos().to_degrees()
        }
        Atan => x[0].atan().to_degrees(),
        Atan2 => x[0].atan2(x[1]).to_degrees(),
        Sqrt => {
            domain(x[0] >= 0.0, Domain::Sqrt)?;
            x[0].sqrt()
        }
        Abs => x[0].abs(),
        Floor => x[0].floor(),
        Ceil => x[0].ceil(),
        Round => x[0].round(),
        Clamp => x[0].max(x[1]).min(x[2]),
        Pow => x[0].powf(x[1]),
        Exp => x[0].exp(),
        Ln => {
            domain(x[0] > 0.0, Domain::Ln)?;
            x[0].ln()
        }
        Approx => f64::from((x[0] - x[1]).abs() <= x[2]),
        Min => x[1..].iter().fold(x[0], |a, &b| a.min(b)),
        Max => x[1..].iter().fold(x[0], |a, &b| a.max(b)),
        Rand => panic!("rand is drawn by the interpreter, not applied"),
    })
}

/// The result of a binary operator on two numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scalar {
    /// From `+ - * / % ^`.
    Num(f64),
    /// From `< <= > >=`.
    Bool(bool),
}

/// Division or remainder by zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DivZero;

/// `p op q` for the arithmetic and ordering operators; `None` for `== != && ||`, which are
/// not only about numbers. `%` is the Euclidean remainder (never negative for a positive
/// divisor), as `docs/language.md` says.
#[inline]
pub fn arith(op: BinOp, p: f64, q: f64) -> Option<Result<Scalar, DivZero>> {
    Some(Ok(match op {
        BinOp::Add => Scalar::Num(p + q),
        BinOp::Sub => Scalar::Num(p - q),
        BinOp::Mul => Scalar::Num(p * q),
        BinOp::Div | BinOp::Rem if q == 0.0 => return Some(Err(DivZero)),
        BinOp::Div => Scalar::Num(p / q),
        BinOp::Rem => Scalar::Num(p.rem_euclid(q)),
        BinOp::Pow => Scalar::Num(p.powf(q)),
        BinOp::Lt => Scalar::Bool(p < q),
        BinOp::Le => Scalar::Bool(p <= q),
        BinOp::Gt => Scalar::Bool(p > q),
        BinOp::Ge => Scalar::Bool(p >= q),
        BinOp::Eq | BinOp::Ne | BinOp::And | BinOp::Or => return None,
    }))
}

/// `==` on two numbers: exact, at run time and when the checker folds, and so is
/// `@Enum` membership (`0.1 + 0.2` is not `0.3`).
#[inline]
pub fn num_eq(p: f64, q: f64) -> bool {
    p == q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_arities_sane() {
        for (i, a) in BUILTINS.iter().enumerate() {
            assert!(BUILTINS[i + 1..].iter().all(|b| b.name != a.name), "{} twice", a.name);
            assert!(a.max_args.is_none_or(|m| m >= a.min_args), "{}", a.name);
        }
    }

    #[test]
    fn remainder_is_euclidean() {
        assert_eq!(arith(BinOp::Rem, -1.0, 3.0), Some(Ok(Scalar::Num(2.0))));
        assert_eq!(arith(BinOp::Rem, 7.0, 3.0), Some(Ok(Scalar::Num(1.0))));
        assert_eq!(arith(BinOp::Rem, 1.0, 0.0), Some(Err(DivZero)));
        assert_eq!(arith(BinOp::Eq, 1.0, 1.0), None);
    }

    #[test]
    fn domains() {
        assert_eq!(apply(Builtin::Sqrt, &[-1.0]), Err(Domain::Sqrt));
        assert_eq!(apply(Builtin::Ln, &[0.0]), Err(Domain::Ln));
        assert_eq!(apply(Builtin::Max, &[1.0, 5.0, 3.0]), Ok(5.0));
        assert_eq!(apply(Builtin::Min, &[4.0, -2.0]), Ok(-2.0));
        assert!((apply(Builtin::Sin, &[90.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!(!num_eq(0.1 + 0.2, 0.3));
    }
}
