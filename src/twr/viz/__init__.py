"""viz layer: rendering, video, the live viewer and plots, one concern a module.

======== ===============================================================================
module   concern
======== ===============================================================================
settings a video's settings, their defaults and ranges, and the checks of frame size,
         frame rate and quality (:class:`~twr.viz.settings.VideoSettings`)
camera   the cameras that follow a run: their names and poses, :class:`CameraRig`
palette  the robots' colours; TWR-A's body painted in a model
gl       the headless OpenGL backend (EGL, OSMesa) and its framebuffer limit
floors   MuJoCo's infinite planes drawn finite, on a coarse grid
traces   the robots' paths: a bounded polyline, drawn as line geoms
ghost    TWR-B drawn as a translucent ghost of TWR-A, with a marker
decor    the ghost and both traces added to a MuJoCo scene (videos and viewer)
overlay  the overlay's lines and their drawing (videos and viewer)
frames   :class:`~twr.viz.frames.FrameRenderer`: off-screen frames of a run
encoder  frames streamed to ffmpeg from a thread of its own
video    :class:`~twr.viz.video.VideoRecorder` (MP4) and ``StillRecorder`` (PNGs)
viewer   ``twr view``: a run live in MuJoCo's viewer
plots    matplotlib figures of a run
======== ===============================================================================
"""
