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
        let log = Expression::parse("log(x)", &["x"]).unwrap();
        assert!(log.eval(&[-1.0]).unwrap_err().contains("NaN"));
    }
}
