"""A configuration of disks in a sheared periodic box, and LAMMPS data files (pure functions).

Positions are stored wrapped into the triclinic box with Lees-Edwards-consistent velocities:
lengths in d_s, velocities in d_s/tau_e, the lab frame (velocities include the affine flow).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np


class ConfigError(ValueError):
    """A configuration or data file that is malformed, truncated or inconsistent."""


@dataclass(frozen=True)
class Config:
    """N disks in the box [0, Lx) x [0, Ly) with tilt xy (the x shift of the image above).

    types: 1 small, 2 big. ids: LAMMPS atom ids (sorted ascending here). strain: accumulated
    shear strain at this state (rate * time summed over the rate chain). rate: the strain rate
    (1/tau_e) the state was sheared at, where known (the end state of a stored run), else None.
    """

    ids: np.ndarray
    types: np.ndarray
    diameters: np.ndarray
    masses: np.ndarray
    pos: np.ndarray  # (N, 2)
    vel: np.ndarray  # (N, 2)
    Lx: float
    Ly: float
    xy: float
    strain: float = 0.0
    rate: float | None = None

    def __post_init__(self):
        n = len(self.ids)
        for name in ("types", "diameters", "masses"):
            if getattr(self, name).shape != (n,):
                raise ConfigError(
                    f"config field {name} has shape {getattr(self, name).shape}, expected ({n},)"
                )
        for name in ("pos", "vel"):
            if getattr(self, name).shape != (n, 2):
                raise ConfigError(
                    f"config field {name} has shape {getattr(self, name).shape}, expected ({n}, 2)"
                )
        if not (self.Lx > 0 and self.Ly > 0 and np.isfinite([self.Lx, self.Ly, self.xy]).all()):
            raise ConfigError(f"bad box Lx={self.Lx!r} Ly={self.Ly!r} xy={self.xy!r}")
        if not (np.isfinite(self.pos).all() and np.isfinite(self.vel).all()):
            raise ConfigError("config has non-finite positions or velocities")
        if not set(np.unique(self.types)) <= {1, 2}:
            raise ConfigError("config types must be 1 (small) or 2 (big)")

    @property
    def N(self) -> int:
        return len(self.ids)

    def with_velocities_scaled(self, factor: float) -> Config:
        """The same state with every velocity multiplied by ``factor`` (see runner.start_scale)."""
        return dataclasses.replace(self, vel=self.vel * float(factor))

    def sha256(self) -> str:
        """Hash of the state (ids, types, diameters, positions, velocities, box): chains record
        the start and end state of every run, so a chain can be checked link by link."""
        import hashlib

        h = hashlib.sha256()
        for a in (self.ids, self.types, self.diameters, self.pos, self.vel):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(np.array([self.Lx, self.Ly, self.xy]).tobytes())
        return h.hexdigest()


def wrap(pos: np.ndarray, vel: np.ndarray, Lx: float, Ly: float, xy: float, dxy_dt: float = 0.0):
    """Wrap positions into the tilted box; an image shift by -n Ly in y shifts x by -n xy and vx by
    -n dxy_dt (Lees-Edwards, LAMMPS ``remap v`` convention). Pass dxy_dt = 0 when the velocities
    were already shifted (as the decks do before writing the end state)."""
    pos, vel = pos.copy(), vel.copy()
    n = np.floor(pos[:, 1] / Ly)
    pos[:, 1] -= n * Ly
    pos[:, 0] -= n * xy
    vel[:, 0] -= n * dxy_dt
    pos[:, 0] -= np.floor((pos[:, 0] - pos[:, 1] * xy / Ly) / Lx) * Lx
    pos[:, 1] = np.where(pos[:, 1] >= Ly, pos[:, 1] - Ly, pos[:, 1])  # round-off at the edge
    return pos, vel


def _header_value(lines, key):
    for ln in lines:
        if ln.rstrip().endswith(key):
            return ln.split()
    raise ConfigError(f"data file has no '{key}' line")


def _sections(lines: list[str], natoms: int) -> dict[str, list[list[str]]]:
    """The rows of the Atoms and Velocities sections (a blank line after each heading)."""
    sections = {}
    i = 0
    while i < len(lines):
        head = lines[i].split("#")[0].strip()
        if head in ("Atoms", "Velocities"):
            rows = [ln.split() for ln in lines[i + 2 : i + 2 + natoms]]
            if len(rows) != natoms or any(not r for r in rows):
                raise ConfigError(
                    f"data file section {head} is truncated: {len(rows)} of {natoms} rows"
                )
            sections[head] = rows
            i += 2 + natoms
        else:
            i += 1
    return sections


def read_data(text: str, masses: dict[int, float]) -> Config:
    """Parse a LAMMPS ``write_data`` file of atom style sphere (2D; z ignored), wrap into the box.

    masses: per type, since the file's density column is 3D-normalised and we set masses by type.
    """
    lines = text.splitlines()
    try:
        natoms = int(_header_value(lines, "atoms")[0])
        xlo, xhi = map(float, _header_value(lines, "xlo xhi")[:2])
        ylo, yhi = map(float, _header_value(lines, "ylo yhi")[:2])
        xy = float(_header_value(lines, "xy xz yz")[0])
    except (ValueError, IndexError) as e:
        raise ConfigError(f"data file header unreadable: {e}") from e
    sections = _sections(lines, natoms)
    if "Atoms" not in sections:
        raise ConfigError("data file has no Atoms section")
    try:
        a = np.array(sections["Atoms"], dtype=float)
        vrows = sections.get("Velocities")
        v = np.array(vrows, dtype=float) if vrows else np.zeros((natoms, 7))
    except ValueError as e:
        raise ConfigError(f"data file has non-numeric entries: {e}") from e
    if a.shape[1] < 7:
        raise ConfigError(
            "data file Atoms section is not atom style sphere (id type diameter density x y z)"
        )
    order = np.argsort(a[:, 0])
    a = a[order]
    if vrows:
        v = v[np.argsort(v[:, 0])]
        if not np.array_equal(v[:, 0], a[:, 0]):
            raise ConfigError("data file Velocities ids do not match Atoms ids")
    types = a[:, 1].astype(np.int64)
    Lx, Ly = xhi - xlo, yhi - ylo
    pos = a[:, 4:6] - np.array([xlo, ylo])
    pos, vel = wrap(pos, v[:, 1:3], Lx, Ly, xy, 0.0)
    try:
        mass = np.array([masses[int(t)] for t in types])
    except KeyError as e:
        raise ConfigError(f"data file has atom type {e} without a mass") from e
    return Config(
        ids=a[:, 0].astype(np.int64),
        types=types,
        diameters=a[:, 2].copy(),
        masses=mass,
        pos=pos,
        vel=vel,
        Lx=Lx,
        Ly=Ly,
        xy=xy,
    )


def write_data(cfg: Config) -> str:
    """LAMMPS data file (atom style sphere, 2D) for ``read_data``, exact to the last bit."""
    r = repr
    out = [
        "LAMMPS data file written by bagnoldwf",
        "",
        f"{cfg.N} atoms",
        "2 atom types",
        "",
        f"0.0 {r(float(cfg.Lx))} xlo xhi",
        f"0.0 {r(float(cfg.Ly))} ylo yhi",
        "-0.5 0.5 zlo zhi",
        f"{r(float(cfg.xy))} 0.0 0.0 xy xz yz",
        "",
        "Atoms # sphere",
        "",
    ]
    # density column: LAMMPS derives the mass from it; the deck resets masses by type afterwards
    vol = np.pi / 6.0 * cfg.diameters**3
    for k in range(cfg.N):
        out.append(
            f"{cfg.ids[k]} {cfg.types[k]} {r(float(cfg.diameters[k]))} "
            f"{r(float(cfg.masses[k] / vol[k]))} {r(float(cfg.pos[k, 0]))} {r(float(cfg.pos[k, 1]))} 0.0"
        )
    out += ["", "Velocities", ""]
    for k in range(cfg.N):
        out.append(
            f"{cfg.ids[k]} {r(float(cfg.vel[k, 0]))} {r(float(cfg.vel[k, 1]))} 0.0 0.0 0.0 0.0"
        )
    return "\n".join(out) + "\n"
