//! NumPy `.npy` export and import of data sets, for training or inspecting them in Python.
//!
//! A data set becomes two arrays with one row per frame:
//!
//! - laser: `N x 181` float32, C order, ranges in metres, beam 0 first;
//! - commands: `N x 2` float32, C order, columns linear (m/s) and angular (rad/s).
//!
//! The header and the time stamps are not stored: [`import`] takes the header and stamps frame
//! `i` at `i * period_s`. It also accepts float64 and Fortran-order arrays, as NumPy may write them.

use crate::dataset::{Dataset, Frame, FrameField, Header, InvalidHeader};
use crate::laser::BEAMS;
use npyz::WriterBuilder;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Columns of the command array.
pub const COMMAND_COLUMNS: usize = 2;

/// Errors exporting or importing `.npy` arrays. Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum NpyError {
    /// A file could not be created.
    #[error("{}: cannot create: {source}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// Writing a file failed.
    #[error("{}: write failed: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// A file could not be opened.
    #[error("{}: cannot open: {source}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// A file does not start with a valid `.npy` header.
    #[error("{}: not a valid .npy file: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The array data could not be read (for example, the file is shorter than its shape says).
    #[error("{}: cannot read the array data: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The array is not 2-D with the right number of columns.
    #[error("{}: array has shape {}, expected (N, {expected_columns})", path.display(), shape_text(shape))]
    WrongShape {
        /// The file.
        path: PathBuf,
        /// The shape found.
        shape: Vec<u64>,
        /// The number of columns required.
        expected_columns: usize,
    },
    /// The array does not hold float32 or float64 numbers.
    #[error("{}: dtype {dtype} is not supported, expected float32 or float64", path.display())]
    UnsupportedDtype {
        /// The file.
        path: PathBuf,
        /// The dtype found, as NumPy writes it (e.g. `'<i8'`).
        dtype: String,
    },
    /// The two arrays have different numbers of rows.
    #[error(
        "{} has {laser_rows} rows but {} has {command_rows}; both need one row per frame",
        laser_path.display(),
        command_path.display()
    )]
    RowMismatch {
        /// The laser file.
        laser_path: PathBuf,
        /// Its rows.
        laser_rows: u64,
        /// The command file.
        command_path: PathBuf,
        /// Its rows.
        command_rows: u64,
    },
    /// An array holds a non-finite number, or a negative range.
    #[error("{}: row {row}, column {column}: {value} is {problem}", path.display())]
    BadValue {
        /// The file.
        path: PathBuf,
        /// 0-based row (frame index).
        row: u64,
        /// 0-based column.
        column: u64,
        /// The value.
        value: f64,
        /// What is wrong with it.
        problem: &'static str,
    },
    /// A frame to export holds a non-finite number or a negative range.
    #[error("frame {frame}: {field} = {value} cannot be exported: it must be finite (and ranges non-negative)")]
    InvalidFrame {
        /// Index of the frame.
        frame: usize,
        /// The field.
        field: FrameField,
        /// Its value.
        value: f64,
    },
    /// The header given to [`import`] is not usable.
    #[error("invalid header for import: {source}")]
    InvalidHeader {
        /// The problem.
        source: InvalidHeader,
    },
}

fn shape_text(shape: &[u64]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// Writes the laser ranges and the commands of `dataset` as two float32 `.npy` files.
pub fn export(dataset: &Dataset, laser_path: &Path, command_path: &Path) -> Result<(), NpyError> {
    // Refuse now what import would refuse later.
    if let Some((frame, (field, value))) =
        dataset.frames.iter().enumerate().find_map(|(i, f)| f.first_invalid().map(|bad| (i, bad)))
    {
        return Err(NpyError::InvalidFrame { frame, field, value });
    }
    let rows = dataset.frames.len() as u64;
    let frames = &dataset.frames;
    write_matrix(laser_path, &[rows, BEAMS as u64], frames.iter().flat_map(|f| f.ranges_m.iter().copied()))?;
    write_matrix(
        command_path,
        &[rows, COMMAND_COLUMNS as u64],
        frames.iter().flat_map(|f| [f.linear_mps, f.angular_rps]),
    )
}

fn write_matrix(path: &Path, shape: &[u64], values: impl IntoIterator<Item = f32>) -> Result<(), NpyError> {
    let file = File::create(path).map_err(|source| NpyError::Create { path: path.to_path_buf(), source })?;
    let mut out = BufWriter::new(file);
    let failed = |source| NpyError::Write { path: path.to_path_buf(), source };
    let mut writer =
        npyz::WriteOptions::<f32>::new().default_dtype().shape(shape).writer(&mut out).begin_nd().map_err(failed)?;
    writer.extend(values).map_err(failed)?;
    writer.finish().map_err(failed)?;
    out.flush().map_err(failed)
}

/// Reads two arrays written by [`export`] (or by NumPy) back into a data set with `header`.
///
/// Accepts float32 or float64 in either byte order and either C or Fortran order. The laser
/// array must be `N x 181` with non-negative finite ranges, the command array `N x 2` with
/// finite values.
pub fn import(laser_path: &Path, command_path: &Path, header: Header) -> Result<Dataset, NpyError> {
    header.validate().map_err(|source| NpyError::InvalidHeader { source })?;
    let laser = Matrix::open(laser_path, BEAMS)?;
    let command = Matrix::open(command_path, COMMAND_COLUMNS)?;
    if laser.rows != command.rows {
        return Err(NpyError::RowMismatch {
            laser_path: laser_path.to_path_buf(),
            laser_rows: laser.rows,
            command_path: command_path.to_path_buf(),
            command_rows: command.rows,
        });
    }
    let laser = laser.read()?;
    let command = command.read()?;
    let period = f64::from(header.period_s);
    let mut frames = Vec::with_capacity(laser.rows as usize);
    for row in 0..laser.rows {
        let mut frame = Frame::zeroed();
        frame.stamp_s = row as f64 * period;
        for (column, range) in frame.ranges_m.iter_mut().enumerate() {
            *range = laser.value(row, column, true)?;
        }
        frame.linear_mps = command.value(row, 0, false)?;
        frame.angular_rps = command.value(row, 1, false)?;
        frames.push(frame);
    }
    Ok(Dataset { header, frames })
}

enum Values {
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// A 2-D float array whose header has been checked.
struct Matrix<T> {
    path: PathBuf,
    rows: u64,
    columns: usize,
    fortran: bool,
    data: T,
}

impl Matrix<npyz::NpyFile<BufReader<File>>> {
    fn open(path: &Path, columns: usize) -> Result<Self, NpyError> {
        let file = File::open(path).map_err(|source| NpyError::Open { path: path.to_path_buf(), source })?;
        let npy = npyz::NpyFile::new(BufReader::new(file))
            .map_err(|source| NpyError::Parse { path: path.to_path_buf(), source })?;
        let rows = match *npy.shape() {
            [rows, c] if c == columns as u64 => rows,
            _ => {
                return Err(NpyError::WrongShape {
                    path: path.to_path_buf(),
                    shape: npy.shape().to_vec(),
                    expected_columns: columns,
                });
            }
        };
        let fortran = npy.order() == npyz::Order::Fortran;
        Ok(Self { path: path.to_path_buf(), rows, columns, fortran, data: npy })
    }

    fn read(self) -> Result<Matrix<Values>, NpyError> {
        let Self { path, rows, columns, fortran, data: npy } = self;
        let unsupported = |path: &Path, dtype: &npyz::DType| NpyError::UnsupportedDtype {
            path: path.to_path_buf(),
            dtype: dtype.descr(),
        };
        let dtype = npy.dtype();
        let size = match &dtype {
            npyz::DType::Plain(ts) if ts.type_char() == npyz::TypeChar::Float => ts.size_field(),
            _ => return Err(unsupported(&path, &dtype)),
        };
        let failed = |source| NpyError::Read { path: path.clone(), source };
        let data = match size {
            4 => Values::F32(npy.into_vec::<f32>().map_err(failed)?),
            8 => Values::F64(npy.into_vec::<f64>().map_err(failed)?),
            _ => return Err(unsupported(&path, &dtype)),
        };
        Ok(Matrix { path, rows, columns, fortran, data })
    }
}

impl Matrix<Values> {
    /// Element (`row`, `column`) as f32, checked finite (and non-negative if `range`).
    fn value(&self, row: u64, column: usize, range: bool) -> Result<f32, NpyError> {
        let (r, c) = (row as usize, column);
        let index = if self.fortran { c * self.rows as usize + r } else { r * self.columns + c };
        let wide = match &self.data {
            Values::F32(v) => v.get(index).copied().map(f64::from),
            Values::F64(v) => v.get(index).copied(),
        };
        let Some(wide) = wide else {
            // npyz reads exactly rows x columns elements, so this means a short read slipped through.
            return Err(NpyError::Read {
                path: self.path.clone(),
                source: io::Error::new(io::ErrorKind::UnexpectedEof, "fewer elements than the shape says"),
            });
        };
        let value = wide as f32;
        let problem = if !value.is_finite() {
            Some(if wide.is_finite() { "too large for float32" } else { "not finite" })
        } else if range && value < 0.0 {
            Some("a negative range")
        } else {
            None
        };
        match problem {
            Some(problem) => {
                Err(NpyError::BadValue { path: self.path.clone(), row, column: column as u64, value: wide, problem })
            }
            None => Ok(value),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::SensorInfo;

    fn header() -> Header {
        Header::new("short", SensorInfo::lms200(0.0), "test", None)
    }

    fn dataset(n: usize) -> Dataset {
        let frames = (0..n)
            .map(|i| {
                let mut f = Frame::zeroed();
                f.stamp_s = i as f64 * 0.1;
                for (b, r) in f.ranges_m.iter_mut().enumerate() {
                    *r = 0.25 + ((b * 3 + i * 11) % 97) as f32 * 0.1013;
                }
                f.linear_mps = 0.1 * i as f32 + 0.05;
                f.angular_rps = -0.3 + 0.07 * i as f32;
                f
            })
            .collect();
        Dataset { header: header(), frames }
    }

    fn write_f64(path: &Path, shape: &[u64], values: &[f64], order: npyz::Order) {
        let mut out = Vec::new();
        let mut w = npyz::WriteOptions::<f64>::new()
            .default_dtype()
            .order(order)
            .shape(shape)
            .writer(&mut out)
            .begin_nd()
            .expect("begin");
        w.extend(values.iter().copied()).expect("extend");
        w.finish().expect("finish");
        std::fs::write(path, out).expect("write");
    }

    #[test]
    fn export_then_import_gives_the_same_numbers() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (laser, command) = (dir.path().join("laser.npy"), dir.path().join("cmd.npy"));
        let data = dataset(5);
        export(&data, &laser, &command).expect("export");
        let back = import(&laser, &command, header()).expect("import");
        assert_eq!(back.frames.len(), 5);
        for (a, b) in back.frames.iter().zip(&data.frames) {
            assert_eq!(a.ranges_m.map(f32::to_bits), b.ranges_m.map(f32::to_bits));
            assert_eq!(a.linear_mps.to_bits(), b.linear_mps.to_bits());
            assert_eq!(a.angular_rps.to_bits(), b.angular_rps.to_bits());
        }
        assert_eq!(back.frames[3].stamp_s, 3.0 * f64::from(0.1f32));

        let bytes = std::fs::read(&laser).expect("read");
        let npy = npyz::NpyFile::new(&bytes[..]).expect("npy");
        assert_eq!(npy.shape(), &[5, 181]);
        assert_eq!(npy.order(), npyz::Order::C);
        assert_eq!(npy.dtype().descr(), "'<f4'");
    }

    #[test]
    fn empty_data_set_round_trips() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (laser, command) = (dir.path().join("l.npy"), dir.path().join("c.npy"));
        export(&dataset(0), &laser, &command).expect("export");
        assert!(import(&laser, &command, header()).expect("import").frames.is_empty());
    }

    #[test]
    fn wrong_shape_is_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (laser, command) = (dir.path().join("laser180.npy"), dir.path().join("cmd.npy"));
        export(&dataset(4), &dir.path().join("ok.npy"), &command).expect("export");
        write_f64(&laser, &[4, 180], &vec![1.0; 4 * 180], npyz::Order::C);
        let err = import(&laser, &command, header()).expect_err("refused");
        assert!(matches!(&err, NpyError::WrongShape { shape, expected_columns: 181, .. } if shape == &[4, 180]));
        let msg = err.to_string();
        assert!(msg.contains("laser180.npy") && msg.contains("(4, 180)"), "{msg}");

        write_f64(&laser, &[724], &vec![1.0; 724], npyz::Order::C);
        let err = import(&laser, &command, header()).expect_err("1-D refused");
        assert!(err.to_string().contains("(724,)"), "{err}");

        let other = dir.path().join("cmd3.npy");
        write_f64(&other, &[4, 3], &[0.0; 12], npyz::Order::C);
        let err = import(&dir.path().join("ok.npy"), &other, header()).expect_err("3 columns refused");
        assert!(matches!(err, NpyError::WrongShape { expected_columns: 2, .. }), "{err}");
    }

    #[test]
    fn float64_and_fortran_order_are_accepted() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (laser, command) = (dir.path().join("l.npy"), dir.path().join("c.npy"));
        let rows = 3;
        let c_laser: Vec<f64> = (0..rows * BEAMS).map(|i| i as f64 * 0.001).collect();
        write_f64(&laser, &[rows as u64, BEAMS as u64], &c_laser, npyz::Order::C);
        // Column-major: element (r, c) at c * rows + r.
        let f_cmd: Vec<f64> = vec![0.1, 0.2, 0.3, -1.0, -2.0, -3.0];
        write_f64(&command, &[rows as u64, 2], &f_cmd, npyz::Order::Fortran);
        let data = import(&laser, &command, header()).expect("import");
        assert_eq!(data.frames.len(), 3);
        assert_eq!(data.frames[2].ranges_m[5], ((2 * BEAMS + 5) as f64 * 0.001) as f32);
        assert_eq!(data.frames[1].linear_mps, 0.2f32);
        assert_eq!(data.frames[1].angular_rps, -2.0f32);
    }

    #[test]
    fn bad_values_and_mismatches_are_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (laser, command) = (dir.path().join("l.npy"), dir.path().join("c.npy"));
        export(&dataset(3), &laser, &command).expect("export");
        let short = dir.path().join("c2.npy");
        export(&dataset(2), &dir.path().join("l2.npy"), &short).expect("export");
        let err = import(&laser, &short, header()).expect_err("mismatch");
        assert!(matches!(err, NpyError::RowMismatch { laser_rows: 3, command_rows: 2, .. }), "{err}");

        let mut values = vec![1.0; 3 * BEAMS];
        values[BEAMS + 7] = -1.0;
        write_f64(&laser, &[3, BEAMS as u64], &values, npyz::Order::C);
        let err = import(&laser, &command, header()).expect_err("negative range");
        assert!(matches!(err, NpyError::BadValue { row: 1, column: 7, .. }), "{err}");
        values[BEAMS + 7] = f64::NAN;
        write_f64(&laser, &[3, BEAMS as u64], &values, npyz::Order::C);
        assert!(matches!(import(&laser, &command, header()), Err(NpyError::BadValue { row: 1, column: 7, .. })));
        values[BEAMS + 7] = 1e300;
        write_f64(&laser, &[3, BEAMS as u64], &values, npyz::Order::C);
        let err = import(&laser, &command, header()).expect_err("too large");
        assert!(err.to_string().contains("too large for float32"), "{err}");

        let mut out = Vec::new();
        let mut w =
            npyz::WriteOptions::<i64>::new().default_dtype().shape(&[3, 2]).writer(&mut out).begin_nd().expect("begin");
        w.extend([0i64; 6]).expect("extend");
        w.finish().expect("finish");
        std::fs::write(&command, out).expect("write");
        export(&dataset(3), &laser, &dir.path().join("unused.npy")).expect("export");
        let err = import(&laser, &command, header()).expect_err("ints refused");
        assert!(matches!(err, NpyError::UnsupportedDtype { .. }), "{err}");
        assert!(err.to_string().contains("c.npy"), "{err}");

        std::fs::write(&command, b"not numpy").expect("write");
        assert!(matches!(import(&laser, &command, header()), Err(NpyError::Parse { .. })));

        let full = std::fs::read(&laser).expect("read");
        std::fs::write(&laser, &full[..full.len() - 10]).expect("write");
        export(&dataset(3), &dir.path().join("unused.npy"), &command).expect("export");
        assert!(matches!(import(&laser, &command, header()), Err(NpyError::Read { .. })));

        let mut bad = dataset(2);
        bad.frames[1].linear_mps = f32::INFINITY;
        assert!(matches!(
            export(&bad, &laser, &command),
            Err(NpyError::InvalidFrame { frame: 1, field: FrameField::Linear, .. })
        ));
    }
}
