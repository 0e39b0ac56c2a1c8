//! Conversions between Python objects and the libraries' types: a config given as a dict, a
//! TOML string, a path or a list of paths; a trace as numpy arrays by column; metrics and other
//! serde values as Python objects; CSV results as arrays by column.

use crate::ConfigError;
use numpy::PyArray1;
use pneubench_sim::{Config, Trace};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::path::PathBuf;

/// Where a config came from, as the CLI names it in errors.
pub struct Loaded {
    /// The parsed config (not yet validated).
    pub config: Config,
    /// Its origin: the path (`a.toml + b.toml` for several), `<dict>` or `<inline>`.
    pub origin: String,
}

fn config_error(e: pneubench_sim::ConfigError) -> PyErr {
    ConfigError::new_err(e.to_string())
}

/// Reads a config from a dict (sections as dicts), a TOML string, a path (`str` naming a
/// `.toml` or existing file, or `os.PathLike`) or a list of paths merged key by key, as the
/// CLI merges several files. `inline` names a dict or a TOML string in errors.
pub fn load(value: &Bound<'_, PyAny>, inline: Option<&str>) -> PyResult<Loaded> {
    if let Ok(dict) = value.cast::<PyDict>() {
        let origin = inline.unwrap_or("<dict>").to_string();
        let table = table_of(dict, &origin, "")?;
        let config = Config::from_table(table, &origin).map_err(config_error)?;
        return Ok(Loaded { config, origin });
    }
    if let Ok(text) = value.cast::<PyString>() {
        let text = text.to_cow()?;
        let text = text.as_ref();
        let is_path = !text.contains('\n')
            && !text.is_empty()
            && (text.ends_with(".toml") || std::path::Path::new(text).is_file());
        if !is_path {
            let origin = inline.unwrap_or("<inline>").to_string();
            let config = Config::from_toml_str(text, &origin).map_err(config_error)?;
            return Ok(Loaded { config, origin });
        }
        return from_paths(vec![PathBuf::from(text)]);
    }
    if value.hasattr("__fspath__")? {
        return from_paths(vec![value.extract::<PathBuf>()?]);
    }
    if value.cast::<PyList>().is_ok() || value.cast::<PyTuple>().is_ok() {
        let paths = value
            .try_iter()?
            .map(|item| item?.extract::<PathBuf>())
            .collect::<PyResult<Vec<_>>>()?;
        if paths.is_empty() {
            return Err(ConfigError::new_err(
                "a list of config files must not be empty",
            ));
        }
        return from_paths(paths);
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "a config is a dict, a TOML string, a path or a list of paths, not {}",
        value.get_type().name()?
    )))
}

fn from_paths(paths: Vec<PathBuf>) -> PyResult<Loaded> {
    let origin = pneubench_sim::config::origin_of(&paths);
    let config = Config::from_paths(&paths).map_err(config_error)?;
    Ok(Loaded { config, origin })
}

/// A dict as a TOML table: str keys; bool, int, float, str, list and dict values; `None`
/// leaves the key out (its default applies).
pub fn table_of(dict: &Bound<'_, PyDict>, origin: &str, path: &str) -> PyResult<toml::Table> {
    let mut table = toml::Table::new();
    for (key, value) in dict.iter() {
        let Ok(key) = key.cast::<PyString>() else {
            return Err(ConfigError::new_err(format!(
                "invalid config {origin}: {}a key must be a string, not {}",
                where_(path),
                key.get_type().name()?
            )));
        };
        let key = key.to_cow()?.into_owned();
        if value.is_none() {
            continue;
        }
        let inner = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        table.insert(key, value_of(&value, origin, &inner)?);
    }
    Ok(table)
}

fn where_(path: &str) -> String {
    if path.is_empty() {
        String::new()
    } else {
        format!("{path}: ")
    }
}

fn value_of(value: &Bound<'_, PyAny>, origin: &str, path: &str) -> PyResult<toml::Value> {
    if let Ok(b) = value.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if value.cast::<PyInt>().is_ok() {
        return match value.extract::<i64>() {
            Ok(i) => Ok(toml::Value::Integer(i)),
            Err(_) => Err(ConfigError::new_err(format!(
                "invalid config {origin}: {path} = {value}: an integer beyond the 64-bit range"
            ))),
        };
    }
    if let Ok(f) = value.cast::<PyFloat>() {
        return Ok(toml::Value::Float(f.value()));
    }
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        return Ok(toml::Value::Table(table_of(d, origin, path)?));
    }
    if value.cast::<PyList>().is_ok() || value.cast::<PyTuple>().is_ok() {
        let items = value
            .try_iter()?
            .enumerate()
            .map(|(i, item)| value_of(&item?, origin, &format!("{path}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    // numpy scalars and other numbers: integers through __index__, then floats.
    if value.hasattr("__index__")? {
        if let Ok(i) = value.extract::<i64>() {
            return Ok(toml::Value::Integer(i));
        }
    }
    if let Ok(f) = value.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(ConfigError::new_err(format!(
        "invalid config {origin}: {path}: a value of type {} has no TOML form (bool, int, \
         float, str, list or dict)",
        value.get_type().name()?
    )))
}

/// The trace's columns (the columns of `trace.csv`, in order) as numpy arrays: float64 for
/// quantities, int64 for `encoder_counts`, bool for the flags, uint8 for `fault_code`, each its
/// own array (no copy: numpy takes over the vector). One pass over the rows, a tile of
/// [`TILE`] rows at a time: the tile stays in the first-level cache while each of its values
/// goes to its column, where a pass per column would read the whole trace once per column (24
/// times); each column grows by `extend`, so nothing is zeroed first.
pub fn trace_dict<'py>(py: Python<'py>, trace: &Trace) -> PyResult<Bound<'py, PyDict>> {
    let rows = &trace.rows;
    let n = rows.len();
    let mut counts = Vec::with_capacity(n);
    let mut stuck = Vec::with_capacity(n);
    let mut saturated = Vec::with_capacity(n);
    let mut lock_engaged = Vec::with_capacity(n);
    let mut fault_code = Vec::with_capacity(n);
    macro_rules! floats {
        ($($name:ident),*) => {{
            const NAMES: &[&str] = &[$(stringify!($name)),*];
            let mut columns: [Vec<f64>; NAMES.len()] =
                std::array::from_fn(|_| Vec::with_capacity(n));
            for tile in rows.chunks(TILE) {
                let mut column = columns.iter_mut();
                $(
                    column
                        .next()
                        .expect("a column per name")
                        .extend(tile.iter().map(|row| row.$name));
                )*
                counts.extend(tile.iter().map(|r| r.encoder_counts));
                stuck.extend(tile.iter().map(|r| r.stuck));
                saturated.extend(tile.iter().map(|r| r.saturated));
                lock_engaged.extend(tile.iter().map(|r| r.lock_engaged));
                fault_code.extend(tile.iter().map(|r| r.fault_code));
            }
            (NAMES, columns)
        }};
    }
    let (names, columns) = floats!(
        t_s,
        x_ref_m,
        v_ref_mps,
        x_m,
        x_encoder_m,
        v_mps,
        v_est_mps,
        error_m,
        s,
        u_n,
        p1_cmd_pa,
        p2_cmd_pa,
        p1_pa,
        p2_pa,
        p1_sensor_pa,
        p2_sensor_pa,
        load_cell_n,
        valve1_v,
        valve2_v
    );
    let mut floats = columns.map(|column| Some(PyArray1::from_vec(py, column).into_any()));
    let mut counts = Some(counts);
    let mut stuck = Some(stuck);
    let mut saturated = Some(saturated);
    let mut lock_engaged = Some(lock_engaged);
    let mut fault_code = Some(fault_code);
    let dict = PyDict::new(py);
    let mut next_float = 0;
    for name in pneubench_sim::trace::CSV_COLUMNS {
        let column = match name {
            "encoder_counts" => {
                PyArray1::from_vec(py, counts.take().unwrap_or_default()).into_any()
            }
            "stuck" => PyArray1::from_vec(py, stuck.take().unwrap_or_default()).into_any(),
            "saturated" => PyArray1::from_vec(py, saturated.take().unwrap_or_default()).into_any(),
            "lock_engaged" => {
                PyArray1::from_vec(py, lock_engaged.take().unwrap_or_default()).into_any()
            }
            "fault_code" => {
                PyArray1::from_vec(py, fault_code.take().unwrap_or_default()).into_any()
            }
            // The float columns come in the order of `names` (that of trace.csv).
            float => match (names.get(next_float), floats.get_mut(next_float)) {
                (Some(&expected), Some(view)) if expected == float => {
                    next_float += 1;
                    view.take().expect("each column once")
                }
                _ => {
                    return Err(crate::InternalError::new_err(format!(
                        "the trace column {float} is not where the conversion expects it"
                    )));
                }
            },
        };
        dict.set_item(name, column)?;
    }
    Ok(dict)
}

/// Rows per tile of [`trace_dict`]: 64 rows of the trace (about 11 KB) fit the first-level
/// cache with a line of each column.
const TILE: usize = 64;

/// A serde value (metrics, estimates) as Python objects: objects as dicts, arrays as lists,
/// numbers as float or int as serde wrote them, `null` as `None`.
pub fn to_py<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64().filter(|_| !n.is_f64()) {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64().filter(|_| !n.is_f64()) {
                u.into_pyobject(py)?.into_any()
            } else {
                PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (key, item) in map {
                dict.set_item(key, to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// Values of one key over many runs as one column: numbers (with `null` as NaN) as a float64
/// array, fixed-length number lists as a 2-D float64 array, booleans as a bool array, anything
/// else as a list.
pub fn column<'py>(py: Python<'py>, values: &[&serde_json::Value]) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    let number = |v: &Value| match v {
        Value::Null => Some(f64::NAN),
        Value::Number(n) => n.as_f64(),
        _ => None,
    };
    if let Some(xs) = values
        .iter()
        .map(|v| number(v))
        .collect::<Option<Vec<f64>>>()
    {
        return Ok(PyArray1::from_vec(py, xs).into_any());
    }
    if let Some(bs) = values
        .iter()
        .map(|v| v.as_bool())
        .collect::<Option<Vec<bool>>>()
    {
        return Ok(PyArray1::from_vec(py, bs).into_any());
    }
    let rows: Option<Vec<Vec<f64>>> = values
        .iter()
        .map(|v| v.as_array().and_then(|a| a.iter().map(number).collect()))
        .collect();
    if let Some(rows) = rows {
        if let Ok(array) = numpy::PyArray2::from_vec2(py, &rows) {
            return Ok(array.into_any());
        }
    }
    let list = PyList::empty(py);
    for v in values {
        list.append(to_py(py, v)?)?;
    }
    Ok(list.into_any())
}

/// CSV text (a header and rows) as a dict of columns: a column whose cells are all numbers or
/// empty is a float64 array (empty as NaN), one of `true`/`false` a bool array, any other a
/// list of str.
pub fn csv_columns<'py>(py: Python<'py>, bytes: &[u8]) -> PyResult<Bound<'py, PyDict>> {
    let mut reader = csv::Reader::from_reader(bytes);
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| crate::RunError::new_err(e.to_string()))?
        .iter()
        .map(String::from)
        .collect();
    let mut cells: Vec<Vec<String>> = vec![Vec::new(); header.len()];
    for record in reader.records() {
        let record = record.map_err(|e| crate::RunError::new_err(e.to_string()))?;
        for (column, cell) in cells.iter_mut().zip(record.iter()) {
            column.push(cell.to_string());
        }
    }
    let dict = PyDict::new(py);
    for (name, column) in header.iter().zip(cells) {
        let numbers: Option<Vec<f64>> = column
            .iter()
            .map(|c| {
                if c.is_empty() {
                    Some(f64::NAN)
                } else {
                    c.parse().ok()
                }
            })
            .collect();
        let flags: Option<Vec<bool>> = column
            .iter()
            .map(|c| match c.as_str() {
                "true" => Some(true),
                "false" => Some(false),
                _ => None,
            })
            .collect();
        match (numbers, flags) {
            (Some(xs), _) => dict.set_item(name, PyArray1::from_vec(py, xs))?,
            (None, Some(bs)) => dict.set_item(name, PyArray1::from_vec(py, bs))?,
            (None, None) => dict.set_item(name, PyList::new(py, column)?)?,
        }
    }
    Ok(dict)
}
