"""Controllers: the controller interface, the basis-function MPC, its control bases and QP solver adapters."""

from noe.control.basis import FAMILIES, BasisSpec, basis_matrix
from noe.control.constraints import QP_INF, OutputConstraints
from noe.control.interface import Controller, UpdateInfo, UpdateStatus
from noe.control.mpc import BasisMPC, CostForm, FloorForm, MPCConfig, StandardMPC
from noe.control.prediction import Prediction, output_rows, predict
from noe.control.qp import DEFAULT_SOLVER, SOLVERS, QPSolution, QPStatus, installed_solvers, make_solver

__all__ = [
    "FAMILIES",
    "BasisSpec",
    "basis_matrix",
    "BasisMPC",
    "Controller",
    "UpdateInfo",
    "UpdateStatus",
    "CostForm",
    "FloorForm",
    "MPCConfig",
    "output_rows",
    "OutputConstraints",
    "Prediction",
    "QP_INF",
    "StandardMPC",
    "predict",
    "DEFAULT_SOLVER",
    "SOLVERS",
    "QPSolution",
    "QPStatus",
    "installed_solvers",
    "make_solver",
]
