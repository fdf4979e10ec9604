//! Where the patient is: a file's voxel axes as directions in RAS (+x left→right, +y
//! posterior→anterior, +z inferior→superior), and the closest canonical orientation (as
//! nibabel's `as_closest_canonical`); `reorient` moves the voxels into it. Pure CPU.

/// The world (RAS) direction of each voxel axis i, j, k, as a file states it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Directions(pub [[f64; 3]; 3]);

/// How `load` treats a file's orientation.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Default,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum OrientationMode {
    /// Voxel axes permuted and flipped to the closest of RAS (the scene contract's default).
    #[default]
    Ras,
    /// The file's voxel order as it is stored.
    Data,
}

/// A voxel-axis permutation with flips: RAS axis r is the file's voxel axis `axes[r]`, reversed
/// where `flips[r]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Reorientation {
    pub axes: [usize; 3],
    pub flips: [bool; 3],
}

impl Reorientation {
    pub fn identity(&self) -> bool {
        self.axes == [0, 1, 2] && self.flips == [false; 3]
    }

    /// The file's orientation code, as ITK and nibabel write it: for each voxel axis, the
    /// patient direction it runs towards (R/L, A/P, S/I).
    pub fn code(&self) -> String {
        let mut code = ['?'; 3];
        for (r, &a) in self.axes.iter().enumerate() {
            code[a] = match (r, self.flips[r]) {
                (0, false) => 'R',
                (0, true) => 'L',
                (1, false) => 'A',
                (1, true) => 'P',
                (2, false) => 'S',
                _ => 'I',
            };
        }
        code.iter().collect()
    }
}

/// What was found and done, for `info` and the log.
#[derive(Clone, Debug, PartialEq)]
pub struct OrientationNote {
    pub found: Reorientation,
    /// The largest angle, in degrees, between a voxel axis and the world axis it was given to.
    pub oblique_deg: f64,
    pub applied: bool,
}

impl std::fmt::Display for OrientationNote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "voxel axes run {}", self.found.code())?;
        if self.oblique_deg > OBLIQUE_DEG {
            write!(f, ", oblique by {:.1}°", self.oblique_deg)?;
        }
        match (self.applied, self.found.identity()) {
            (_, true) => write!(f, " (already RAS)"),
            (true, false) => write!(f, "; permuted and flipped to RAS"),
            (false, false) => write!(f, "; kept in the file's order (--orientation data)"),
        }
    }
}

/// Axes further than this from a world axis make the acquisition oblique (a warning).
pub const OBLIQUE_DEG: f64 = 0.5;

/// The permutation and flips that bring each voxel axis nearest to a world axis: the largest
/// absolute component first, each world axis taken once.
pub fn closest_canonical(directions: &Directions) -> Result<(Reorientation, f64), String> {
    let mut unit = directions.0;
    for (a, d) in unit.iter_mut().enumerate() {
        let length = d.iter().map(|c| c * c).sum::<f64>().sqrt();
        if !(length.is_finite() && length > 0.0) {
            return Err(format!("voxel axis {a} has no direction ({d:?})"));
        }
        d.iter_mut().for_each(|c| *c /= length);
    }
    let mut axes = [usize::MAX; 3];
    let mut flips = [false; 3];
    let mut taken_voxel = [false; 3];
    for _ in 0..3 {
        let mut best: Option<(usize, usize, f64)> = None;
        for (a, d) in unit.iter().enumerate().filter(|(a, _)| !taken_voxel[*a]) {
            for (r, c) in d.iter().enumerate().filter(|(r, _)| axes[*r] == usize::MAX) {
                if best.is_none_or(|(_, _, m)| c.abs() > m) {
                    best = Some((a, r, c.abs()));
                }
            }
        }
        let (a, r, _) = best.expect("an axis is left each round");
        axes[r] = a;
        flips[r] = unit[a][r] < 0.0;
        taken_voxel[a] = true;
    }
    let oblique = (0..3)
        .map(|r| unit[axes[r]][r].abs().min(1.0).acos().to_degrees())
        .fold(0.0, f64::max);
    if oblique > 45.0 {
        return Err(format!(
            "the voxel axes {directions:?} are degenerate (an axis {oblique:.0}° from every world axis left to it)"
        ));
    }
    Ok((Reorientation { axes, flips }, oblique))
}

/// LPS directions (DICOM's and ITK's patient space) as RAS: x and y reversed.
pub fn from_lps(lps: [[f64; 3]; 3]) -> Directions {
    Directions(lps.map(|[x, y, z]| [-x, -y, z]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_leaves_the_volume() {
        let d = Directions([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        let (how, oblique) = closest_canonical(&d).unwrap();
        assert!(how.identity() && oblique == 0.0 && how.code() == "RAS");
    }

    #[test]
    fn degenerate_axes_are_refused() {
        let d = Directions([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!(closest_canonical(&d).is_err());
        let zero = Directions([[0.0; 3], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!(closest_canonical(&zero)
            .unwrap_err()
            .contains("no direction"));
    }
}
