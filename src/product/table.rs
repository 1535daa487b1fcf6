//! A table of numbers: the rows a sensor reports per transducer, per stripe column or per frame.
//! `output/` writes it as text ([`Table::text`]); the Python package hands its columns over as
//! arrays. Each column says how it is printed, so the files keep their fixed decimals.

/// A table: named columns of equal length.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The text's separator: `,` (CSV) or ` ` (TUM trajectories).
    pub separator: char,
    /// How the header line is written.
    pub header: Header,
    /// The columns, in file order.
    pub columns: Vec<Column>,
}

/// How a table's text begins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Header {
    /// A line of the column names (CSV).
    Names,
    /// The names as a comment (`# ` first, as TUM files have it).
    Comment,
    /// None: the rows only (KITTI label files).
    None,
}

/// One named column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Its header name (units as a suffix: `distance_m`).
    pub name: &'static str,
    /// Its values.
    pub values: Values,
}

/// A column's values and how they are printed.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// Integers.
    Int(Vec<i64>),
    /// Reals with a fixed number of decimals; `inf` and `-inf` as such, NaN as an empty field.
    Fixed(usize, Vec<f64>),
    /// Words (no separators inside).
    Text(Vec<String>),
}

impl Values {
    /// The number of values.
    pub fn len(&self) -> usize {
        match self {
            Values::Int(v) => v.len(),
            Values::Fixed(_, v) => v.len(),
            Values::Text(v) => v.len(),
        }
    }

    /// Whether the column is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values as reals (words as NaN).
    pub fn to_f64(&self) -> Vec<f64> {
        match self {
            Values::Int(v) => v.iter().map(|&x| x as f64).collect(),
            Values::Fixed(_, v) => v.clone(),
            Values::Text(v) => vec![f64::NAN; v.len()],
        }
    }

    fn write(&self, row: usize, out: &mut String) {
        use std::fmt::Write as _;
        match self {
            Values::Int(v) => {
                let _ = write!(out, "{}", v[row]);
            }
            Values::Fixed(_, v) if v[row].is_nan() => {}
            Values::Fixed(decimals, v) => {
                let _ = write!(out, "{:.*}", decimals, v[row]);
            }
            Values::Text(v) => out.push_str(&v[row]),
        }
    }
}

impl Column {
    /// An integer column.
    pub fn int(name: &'static str, values: impl IntoIterator<Item = i64>) -> Column {
        Column { name, values: Values::Int(values.into_iter().collect()) }
    }

    /// A column of words.
    pub fn text(name: &'static str, values: Vec<String>) -> Column {
        Column { name, values: Values::Text(values) }
    }

    /// A real column printed with `decimals` decimals.
    pub fn fixed(name: &'static str, decimals: usize, values: impl IntoIterator<Item = f64>) -> Column {
        Column { name, values: Values::Fixed(decimals, values.into_iter().collect()) }
    }
}

impl Table {
    /// A CSV table of `columns`.
    pub fn csv(columns: Vec<Column>) -> Table {
        Table { separator: ',', header: Header::Names, columns }
    }

    /// The number of rows (the shortest column's length).
    pub fn rows(&self) -> usize {
        self.columns.iter().map(|c| c.values.len()).min().unwrap_or(0)
    }

    /// The header line, without its newline.
    pub fn header(&self) -> String {
        let names: Vec<&str> = self.columns.iter().map(|c| c.name).collect();
        let line = names.join(&self.separator.to_string());
        match self.header {
            Header::Names => line,
            Header::Comment => format!("# {line}"),
            Header::None => String::new(),
        }
    }

    /// The header line and one line per row, each ending in a newline.
    pub fn text(&self) -> String {
        let sep = self.separator;
        let mut out = self.header();
        if self.header != Header::None {
            out.push('\n');
        }
        for row in 0..self.rows() {
            for (i, c) in self.columns.iter().enumerate() {
                if i > 0 {
                    out.push(sep);
                }
                c.values.write(row, &mut out);
            }
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prints_fixed_decimals_infinities_and_blanks() {
        let t = Table::csv(vec![
            Column::int("index", [0, 1, 2]),
            Column::fixed("x_m", 4, [1.23456, f64::INFINITY, f64::NAN]),
            Column::fixed("t_s", 1, [-0.26, f64::NEG_INFINITY, 3.0]),
        ]);
        assert_eq!(t.text(), "index,x_m,t_s\n0,1.2346,-0.3\n1,inf,-inf\n2,,3.0\n");
        let tum =
            Table { separator: ' ', header: Header::Comment, columns: vec![Column::fixed("timestamp", 2, [0.5])] };
        assert_eq!(tum.text(), "# timestamp\n0.50\n");
        let words = vec!["Car".to_string(), "Pedestrian".to_string()];
        let kitti = Table {
            separator: ' ',
            header: Header::None,
            columns: vec![Column::text("type", words), Column::int("n", [1, 2])],
        };
        assert_eq!(kitti.text(), "Car 1\nPedestrian 2\n");
    }
}
