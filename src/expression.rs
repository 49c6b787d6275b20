//! Fields written as expressions of position (and time) in a scene, e.g. `"-100 * x"`, parsed
//! once by `exmex` and evaluated per particle.

use exmex::prelude::*;

/// The most variables an expression may be parsed for (x, y, z and t).
pub const MAX_VARIABLES: usize = 4;

/// A scalar expression of some of the variables it was parsed for, with the map from those
/// variables to the expression's own (exmex orders a parsed expression's variables
/// alphabetically and keeps only those that occur).
#[derive(Debug, Clone)]
pub struct Expression {
    expr: FlatEx<f64>,
    /// For each of the expression's variables, its index among the allowed ones.
    slots: Vec<usize>,
}

impl Expression {
    /// Parses `text` as an expression of the `variables` (e.g. `["x", "y", "t"]`); a syntax error
    /// or a variable not among them is an error that says which.
    pub fn parse(text: &str, variables: &[&str]) -> Result<Self, String> {
        assert!(variables.len() <= MAX_VARIABLES, "at most {MAX_VARIABLES} variables");
        if let Some(at) = negated_power(text) {
            return Err(format!(
                "`{text}`: the power after the minus sign at character {at} is ambiguous (exmex reads `-x^2` as \
                 `(-x)^2`); write `-(x^2)` or `(-x)^2`"
            ));
        }
        let expr = FlatEx::<f64>::parse(text).map_err(|e| format!("`{text}` does not parse: {e}"))?;
        let slots = expr
            .var_names()
            .iter()
            .map(|name| {
                variables.iter().position(|v| v == name).ok_or_else(|| {
                    format!("`{text}` uses `{name}`, which is not one of its variables ({})", variables.join(", "))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { expr, slots })
    }

    /// Each of `texts` parsed as by [`parse`](Self::parse); an error gives the index of the
    /// first text that does not parse and why.
    pub fn parse_each(texts: &[String], variables: &[&str]) -> Result<Vec<Self>, (usize, String)> {
        texts.iter().enumerate().map(|(k, text)| Self::parse(text, variables).map_err(|e| (k, e))).collect()
    }

    /// The value at `values` (one per allowed variable, in the order they were given to
    /// [`parse`](Self::parse)); a non-finite result is an error.
    pub fn eval(&self, values: &[f64]) -> Result<f64, String> {
        let mut args = [0.0; MAX_VARIABLES];
        for (arg, &slot) in args.iter_mut().zip(&self.slots) {
            *arg = values[slot];
        }
        let value = self.expr.eval(&args[..self.slots.len()]).map_err(|e| format!("`{}`: {e}", self.expr))?;
        if value.is_finite() {
            Ok(value)
        } else {
            Err(format!("`{}` is {value} at {values:?}", self.expr))
        }
    }
}

/// The position (from 1) of a unary minus whose operand is raised to a power, as in `-x^2` or
/// `exp(-(t/2)^2)`, if any. exmex gives unary operators precedence over `^`, so it reads
/// `-x^2` as `(-x)^2` where every convention of mathematics (and Python, and Fortran) reads
/// `-(x^2)`; such an expression is refused rather than silently evaluated the other way.
fn negated_power(text: &str) -> Option<usize> {
    let chars: Vec<char> = text.chars().collect();
    let next_non_space = |mut k: usize| {
        while k < chars.len() && chars[k].is_whitespace() {
            k += 1;
        }
        k
    };
    // The end (exclusive) of the group opened at `open`.
    let close_of = |open: usize| {
        let mut depth = 0;
        for (k, &c) in chars.iter().enumerate().skip(open) {
            match c {
                '(' => depth += 1,
                ')' => {
                    depth -= 1;
                    if depth == 0 {
                        return k + 1;
                    }
                }
                _ => {}
            }
        }
        chars.len()
    };
    let mut previous: Option<char> = None;
    for (k, &c) in chars.iter().enumerate() {
        if c.is_whitespace() {
            continue;
        }
        let unary = c == '-' && previous.is_none_or(|p| "(,+-*/^".contains(p));
        previous = Some(c);
        if !unary {
            continue;
        }
        // The operand: a number, a name (with its call's parentheses), or a group.
        let mut end = next_non_space(k + 1);
        if end < chars.len() && chars[end] == '(' {
            end = close_of(end);
        } else {
            while end < chars.len() && (chars[end].is_alphanumeric() || chars[end] == '_' || chars[end] == '.') {
                end += 1;
            }
            let call = next_non_space(end);
            if call < chars.len() && chars[call] == '(' {
                end = close_of(call);
            }
        }
        let after = next_non_space(end);
        if after < chars.len() && chars[after] == '^' {
            return Some(k + 1);
        }
    }
    None
}

/// A vector field of one expression per component, evaluated at `values` [units of the field].
pub fn vector_at<const D: usize>(
    components: &[Expression],
    values: &[f64],
) -> Result<crate::domain::Vector<D>, String> {
    let mut v = crate::domain::Vector::<D>::zeros();
    for (a, component) in components.iter().enumerate().take(D) {
        v[a] = component.eval(values).map_err(|e| format!("component {a}: {e}"))?;
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variables_map_to_their_slots_whatever_their_order() {
        let e = Expression::parse("2 * y - x + sin(0)", &["x", "y", "z"]).unwrap();
        assert_eq!(e.eval(&[1.0, 3.0, 100.0]).unwrap(), 5.0);
        let constant = Expression::parse("4.5", &["x", "y"]).unwrap();
        assert_eq!(constant.eval(&[1.0, 2.0]).unwrap(), 4.5);
    }

    #[test]
    fn unknown_variables_syntax_errors_and_non_finite_values_are_errors() {
        let e = Expression::parse("x + w", &["x", "y"]).unwrap_err();
        assert!(e.contains("`w`") && e.contains("x, y"), "{e}");
        assert!(Expression::parse("x +* (", &["x"]).unwrap_err().contains("does not parse"));
        for ambiguous in ["-x^2", "exp(-(x / 2)^2)", "1 + -sin(x)^2", "2 * - x ^ 2"] {
            let e = Expression::parse(ambiguous, &["x"]).unwrap_err();
            assert!(e.contains("ambiguous") && e.contains("-(x^2)"), "{ambiguous}: {e}");
        }
        for fine in ["-(x^2)", "(-x)^2", "1 - x^2", "-x * 2", "x^-2", "2^(-x)"] {
            assert!(Expression::parse(fine, &["x"]).is_ok(), "{fine}");
        }
        assert_eq!(Expression::parse("-(x^2)", &["x"]).unwrap().eval(&[2.0]).unwrap(), -4.0);
        assert_eq!(Expression::parse("1 - x^2", &["x"]).unwrap().eval(&[2.0]).unwrap(), -3.0);
        let log = Expression::parse("log(x)", &["x"]).unwrap();
        assert!(log.eval(&[-1.0]).unwrap_err().contains("NaN"));
    }
}
