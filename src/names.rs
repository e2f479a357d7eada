//! Choices made by name: the enumerations a script or a settings file selects with a
//! word (`kinematics: "finite"`, `contact_solver: "newton"`, …), parsed, listed and
//! deserialised one way.

/// An enumeration whose values a user selects by name.
pub trait Named: Copy + PartialEq + Sized + 'static {
    /// Every value with its name, in the order messages and documentation list them.
    const NAMES: &'static [(&'static str, Self)];

    /// The value called `name`, if any.
    fn parse(name: &str) -> Option<Self> {
        Self::NAMES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
    }

    /// This value's name.
    fn name(self) -> &'static str {
        Self::NAMES
            .iter()
            .find(|(_, v)| *v == self)
            .map_or("", |(n, _)| *n)
    }

    /// The names, quoted and joined for a message or a table: `"a", "b" or "c"`.
    fn allowed() -> String {
        let names: Vec<&str> = Self::NAMES.iter().map(|(n, _)| *n).collect();
        quoted(&names)
    }
}

/// `names` quoted and joined for a message: `"a", "b" or "c"`.
pub fn quoted(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
    match q.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
    }
}

/// [`Named::allowed`] as a plain function, for tables of function pointers.
pub fn allowed<T: Named>() -> String {
    T::allowed()
}

/// Whether `name` names a value of `T`, as a plain function (see [`allowed`]).
pub fn is_name_of<T: Named>(name: &str) -> bool {
    T::parse(name).is_some()
}

/// Serde `deserialize_with` for a [`Named`] field: the value from its name, an error
/// listing the allowed names otherwise.
pub fn deserialize<'de, D, T>(d: D) -> std::result::Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Named,
{
    let name = <String as serde::Deserialize>::deserialize(d)?;
    T::parse(&name)
        .ok_or_else(|| serde::de::Error::custom(format!("\"{name}\": allowed {}", T::allowed())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy, Debug, PartialEq)]
    enum Abc {
        A,
        B,
        C,
    }

    impl Named for Abc {
        const NAMES: &'static [(&'static str, Self)] =
            &[("a", Abc::A), ("b", Abc::B), ("c", Abc::C)];
    }

    #[test]
    fn names_round_trip_and_list_in_order() {
        for (n, v) in Abc::NAMES {
            assert_eq!(Abc::parse(n), Some(*v));
            assert_eq!(v.name(), *n);
        }
        assert_eq!(Abc::parse("d"), None);
        assert_eq!(Abc::allowed(), "\"a\", \"b\" or \"c\"");
    }
}
