"""rasr: metric UAV navigation from image pairs (RASR, the PairUAV method), from NumPy.

The C++ library itself, without torch: arrays in, arrays out, read in place (no copies), the
GIL released in every long call.

    import rasr
    nav = rasr.Navigator(backbone="model.pth", heads=["a.pt", "b.pt", "c.pt", "d.pt"])
    r = nav.navigate(current_rgb, goal_rgb)     # HxWx3 uint8 arrays (or image paths)
    r.heading_deg, r.distance_m

    cal = rasr.Calibration.release()            # the bundled released calibration
    heading, distance = cal.command(candidates, phi)   # (N, 4), (N,) float64: a whole split

Also: rasr.load_head (distance heads), rasr.descriptor (the 422-value descriptor),
rasr.read_checkpoint / rasr.write_checkpoint (torch .pt/.pth and safetensors as NumPy),
rasr.fit (the calibration fit of rasr-fit), rasr.read_feature_table.

Errors are rasr.Error, one subclass per kind of the C++ rasr::Error (ErrorKind); each is also the
matching built-in exception: InputError, ConfigError and InvalidArgument are ValueErrors,
FormatError (a file that cannot be read), IoError (the operating system refused a file operation:
.errno and .filename set) and FileNotFoundError (IoError's ENOENT) are OSErrors, and
DependencyError (LibTorch, OpenCV or the allocator failed) is a RuntimeError.
"""

import builtins as _builtins
import os as _os

import numpy as _np


class Error(Exception):
    """Any rasr failure; the message names the file, row, key or argument concerned."""


class InputError(Error, ValueError):
    """Input data that cannot be used: arrays of the wrong dtype, shape or layout, non-finite
    values, unusable images, bad table rows."""


class ConfigError(Error, ValueError):
    """A configuration or model file that is malformed or inconsistent."""


class InvalidArgument(Error, ValueError):
    """A broken documented precondition (wrong sizes, invalid parameters)."""


class FormatError(Error, OSError):
    """A file whose container or serialisation (zip, pickle, npy, safetensors) cannot be read."""


class IoError(Error, OSError):
    """The operating system refused an operation on a file (.errno and .filename set)."""


class FileNotFoundError(IoError, _builtins.FileNotFoundError):
    """A file that does not exist (errno ENOENT, .filename set)."""


class DependencyError(Error, RuntimeError):
    """A failure inside a dependency (LibTorch, OpenCV, the allocator), with its original text."""


class Tensor(_np.ndarray):
    """A torch tensor of a checkpoint, as a NumPy array (an ndarray subclass: NumPy functions take
    it). rasr.write_checkpoint writes it back as a torch tensor, where a plain ndarray stays a
    NumPy array. Make one with rasr.Tensor(array) (no copy for an ndarray)."""

    def __new__(cls, data):
        return _np.asarray(data).view(cls)


class BFloat16Tensor(Tensor):
    """A bfloat16 torch tensor, which NumPy cannot hold: its bits as uint16 (the upper half of the
    float32 bits; (bits.astype(np.uint32) << 16).view(np.float32) gives the values)."""


from . import _layout  # noqa: E402
from . import _rasr  # noqa: E402

# The C++ library's RASR_VERSION_STRING (rasr/version.hpp); rasr.version() adds the git commit.
__version__ = _rasr.__version__


def version():
    """"MAJOR.MINOR.PATCH (git <commit>)" of the compiled library, as rasr::version()."""
    return _rasr._version_full


_rasr._set_error_classes(Error, ConfigError, InputError, FormatError, InvalidArgument, FileNotFoundError, IoError,
                         DependencyError)
# The bundled models lie at a fixed place relative to this package, in the build tree and in an
# install (<prefix>/share/rasr/models): found from here, so an install can be moved.
_rasr._register_models_dir(_os.path.normpath(_os.path.join(_os.path.dirname(__file__), _layout.MODELS_DIR)))

from ._rasr import (  # noqa: E402
    Calibration,
    FitResult,
    Head,
    descriptor,
    descriptor_names,
    fit,
    fit_heading_transform,
    fit_weights,
    load_head,
    models_dir,
    read_checkpoint,
    read_feature_table,
    release_dir,
    self_pairs,
    write_checkpoint,
)

has_navigator = _rasr.has_navigator
if has_navigator:
    from ._rasr import NavigationResult, Navigator, StopSource, read_image  # noqa: E402,F401

# help() and repr() name the classes as users import them.
for _cls in (Calibration, FitResult, Head) + ((Navigator, NavigationResult, StopSource) if has_navigator else ()):
    _cls.__module__ = __name__

__all__ = [
    "Error", "InputError", "ConfigError", "InvalidArgument", "FormatError", "FileNotFoundError", "IoError",
    "DependencyError",
    "Tensor", "BFloat16Tensor", "Calibration", "FitResult", "Head", "descriptor", "descriptor_names",
    "fit", "fit_heading_transform", "fit_weights", "load_head", "models_dir", "read_checkpoint",
    "read_feature_table", "release_dir", "self_pairs", "write_checkpoint", "has_navigator",
] + (["Navigator", "NavigationResult", "StopSource", "read_image"] if has_navigator else [])
