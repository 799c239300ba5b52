//! The names a bind is run with, each as the core takes it and as the parser reads it (`NAMES`, Python's
//! `OPTION_NAMES`): the boundary data, the solver, the equation, the outside rule, the form. The method
//! itself is described in `method.rs`, the options' labels and ranges in `options.rs`; the stages take these
//! types and never the other way round.

use crate::{Error, Result};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundaryKind {
    Mvc,
    Clamped,
    /// No boundary data: the weights are free on the cage faces, only the cage vertices are constrained
    /// (Stokes only, see `solve/free_boundary.rs`). Points outside the grid's node set read mean value
    /// coordinates where data are asked for.
    Free,
}

impl BoundaryKind {
    /// Every name the parser accepts: Python's `OPTION_NAMES["boundary"]`, which the typed stub is
    /// checked against.
    pub const NAMES: &'static [(&'static str, BoundaryKind)] =
        &[("mvc", BoundaryKind::Mvc), ("clamped", BoundaryKind::Clamped), ("free", BoundaryKind::Free)];
}

impl std::str::FromStr for BoundaryKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match Self::NAMES.iter().find(|(name, _)| *name == s) {
            Some(&(_, kind)) => Ok(kind),
            None => Err(Error::UnknownChoice {
                option: "boundary data",
                value: s.into(),
                allowed: "\"mvc\" (mean value slopes, exactly linearly precise), \"clamped\" (zero slope) or \"free\" (only the cage vertices constrained)".into(),
            }),
        }
    }
}

/// Which equation the weights solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Equation {
    /// Harmonic coordinates: the 7-point Laplacian.
    Laplace,
    /// Stokes coordinates: the compact biharmonic scheme.
    Biharmonic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    Multigrid,
    Jacobi,
    Direct,
}

impl SolverKind {
    /// Every name the parser accepts: Python's `OPTION_NAMES["solver"]`, which the typed stub is checked
    /// against.
    pub const NAMES: &'static [(&'static str, SolverKind)] = &[
        ("multigrid", SolverKind::Multigrid),
        ("mg", SolverKind::Multigrid),
        ("auto", SolverKind::Multigrid),
        ("direct", SolverKind::Direct),
        ("cholesky", SolverKind::Direct),
        ("jacobi", SolverKind::Jacobi),
    ];
}

impl std::str::FromStr for SolverKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match Self::NAMES.iter().find(|(name, _)| *name == s) {
            Some(&(_, kind)) => Ok(kind),
            None => Err(Error::UnknownChoice {
                option: "solver",
                value: s.into(),
                allowed: "\"multigrid\" (fast, default), \"direct\" (sparse Cholesky, small grids) or \"jacobi\" (damped, reference on tiny grids)".into(),
            }),
        }
    }
}

/// Points outside the cage (winding number below 1/2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outside {
    /// Weights from the boundary data extended outside (mean value coordinates or the closest hat):
    /// finite, summing to one, continuous across the cage.
    Deform,
    /// Zero weight rows: in the offset form p' = p + W (C' − C) these points stay where they are.
    Fixed,
    /// Refuse the bind, saying how many points lie outside.
    Refuse,
}

impl Outside {
    /// Every name the parser accepts: Python's `OPTION_NAMES["outside"]`, which the typed stub is checked
    /// against.
    pub const NAMES: &'static [(&'static str, Outside)] =
        &[("deform", Outside::Deform), ("fixed", Outside::Fixed), ("refuse", Outside::Refuse)];
}

impl std::str::FromStr for Outside {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match Self::NAMES.iter().find(|(name, _)| *name == s) {
            Some(&(_, rule)) => Ok(rule),
            None => Err(Error::UnknownChoice {
                option: "outside rule",
                value: s.into(),
                allowed: "\"deform\" (extend the weights), \"fixed\" (leave those points in place) or \"refuse\"".into(),
            }),
        }
    }
}

/// How a binding holds its weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Form {
    /// W itself, points x handles.
    Dense,
    /// Per point 8 grid nodes and their trilinear coefficients, per node its weights (`grid_form.rs`):
    /// N x 8 + M x C numbers, and exact where the node rows are.
    Grid,
}

impl Form {
    /// Every name the parser accepts: Python's `OPTION_NAMES["form"]`.
    pub const NAMES: &'static [(&'static str, Form)] = &[("dense", Form::Dense), ("grid", Form::Grid)];
}

impl std::str::FromStr for Form {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match Self::NAMES.iter().find(|(name, _)| *name == s) {
            Some(&(_, form)) => Ok(form),
            None => Err(Error::UnknownChoice {
                option: "form",
                value: s.into(),
                allowed: "\"dense\" (the weight matrix) or \"grid\" (weights at the grid nodes, interpolated)".into(),
            }),
        }
    }
}
