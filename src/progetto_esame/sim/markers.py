"""QR marker images: generated with the ``qrcode`` library from the marker's text.

The simulator textures each marker quad with :func:`qr_texture`; the detector side
lives in :mod:`progetto_esame.perception` (the viewing geometry in :mod:`.viewing`).
"""
import numpy as np

__all__ = ['qr_modules', 'qr_texture']


def qr_modules(text: str, border: int = 1) -> np.ndarray:
    """The QR symbol encoding ``text`` as a boolean matrix (True = dark module).

    ``border`` is the white quiet zone in modules around the symbol; the printed
    marker keeps it small so that its modules are as large as possible on a
    0.16 m square (the wall around it completes the quiet zone)."""
    import qrcode  # python3-qrcode
    qr = qrcode.QRCode(version=None, error_correction=qrcode.constants.ERROR_CORRECT_M,
                       box_size=1, border=border)
    qr.add_data(text)
    qr.make(fit=True)
    return np.array(qr.get_matrix(), dtype=bool)


def qr_texture(text: str, pixels_per_module: int = 16, border: int = 1) -> np.ndarray:
    """A grey-level image (uint8, 255 white, 0 black) of the QR marker for ``text``."""
    m = qr_modules(text, border)
    img = np.where(m, 0, 255).astype(np.uint8)
    return np.kron(img, np.ones((pixels_per_module, pixels_per_module), dtype=np.uint8))
