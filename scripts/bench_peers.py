"""make bench-peers, the VTK side: renders the orbit of a scene file that
scripts/bench_peers.lua wrote with VTK's vtkFixedPointVolumeRayCastMapper (2 threads)
under lodcast's conventions, saves frame 1 as PNG and prints
"RESULT median=MS", the median wall time of Render() over the orbit.

    python3 scripts/bench_peers.py SCENE.json | --version

Needs VTK 9 (Debian: python3-vtk9) and an X server (run it under xvfb-run).
"""
import json
import statistics
import sys
import time

import vtkmodules.vtkRenderingOpenGL2  # noqa: F401 (the render window)
import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401 (the ray caster's image display)
from vtkmodules.vtkCommonCore import vtkVersion
from vtkmodules.vtkCommonDataModel import vtkPiecewiseFunction
from vtkmodules.vtkIOImage import vtkNrrdReader, vtkPNGWriter
from vtkmodules.vtkRenderingCore import (vtkColorTransferFunction, vtkRenderer, vtkRenderWindow, vtkVolume,
                                         vtkVolumeProperty, vtkWindowToImageFilter)
from vtkmodules.vtkRenderingVolume import vtkFixedPointVolumeRayCastMapper


def volume_image(scene):
    """The L0 voxels, placed as lodcast places them: VTK samples at points, lodcast's
    voxel (i,j,k) has its value at the cell centre (i+0.5)*spacing, so the origin is
    half a voxel in. VTK's box is then the points' extent, half a voxel inside
    lodcast's [0, N) on every face; padding and cropping back to [0, N) did not
    bring the images closer, so that half voxel stays a known difference."""
    reader = vtkNrrdReader()
    reader.SetFileName(scene["nrrd"])
    reader.Update()
    image = reader.GetOutput()
    if list(image.GetDimensions()) != scene["dims"]:
        sys.exit("bench_peers.py: %s has dims %s, not %s" % (scene["nrrd"], image.GetDimensions(), scene["dims"]))
    image.SetSpacing(scene["spacing"])
    image.SetOrigin([0.5 * s for s in scene["spacing"]])
    return image


def volume_property(scene):
    """lodcast's TF: points over values normalised to the data's min..max, mapped
    back to data units; opacity for a step of one voxel of the smallest spacing."""
    lo, hi = scene["range"]
    colour, opacity = vtkColorTransferFunction(), vtkPiecewiseFunction()
    for value, r, g, b, a in scene["tf"]:
        colour.AddRGBPoint(lo + value * (hi - lo), r, g, b)
        opacity.AddPoint(lo + value * (hi - lo), a)
    prop = vtkVolumeProperty()
    prop.SetColor(colour)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(min(scene["spacing"]))
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    return prop


def mapper_for(scene, image):
    mapper = vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(image)
    mapper.SetNumberOfThreads(2)
    # lodcast's step, fixed: no adjusting to the frame rate or to the input spacing.
    mapper.AutoAdjustSampleDistancesOff()
    mapper.LockSampleDistanceToInputSpacingOff()
    mapper.SetSampleDistance(scene["step"] * min(scene["spacing"]))
    mapper.SetImageSampleDistance(1.0)
    return mapper


def set_camera(renderer, cam):
    """lodcast's orthographic view height is twice VTK's parallel scale."""
    vc = renderer.GetActiveCamera()
    vc.ParallelProjectionOn()
    vc.SetPosition(cam["eye"])
    vc.SetFocalPoint(cam["target"])
    vc.SetViewUp(cam["up"])
    vc.SetParallelScale(0.5 * cam["ortho_height"])
    renderer.ResetCameraClippingRange()


def save_png(window, path):
    grab = vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()
    grab.Update()
    writer = vtkPNGWriter()
    writer.SetFileName(path)
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()


def main():
    if sys.argv[1:] == ["--version"]:
        print("VTK " + vtkVersion.GetVTKVersion())
        return
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    with open(sys.argv[1]) as f:
        scene = json.load(f)
    volume = vtkVolume()
    volume.SetMapper(mapper_for(scene, volume_image(scene)))
    volume.SetProperty(volume_property(scene))
    renderer = vtkRenderer()
    renderer.SetBackground(0, 0, 0)
    renderer.AddVolume(volume)
    window = vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(scene["width"], scene["height"])
    window.AddRenderer(renderer)

    cameras = scene["cameras"]
    set_camera(renderer, cameras[0])
    window.Render()  # warm-up: builds the mapper's tables
    times = []
    for cam in cameras:
        set_camera(renderer, cam)
        start = time.perf_counter()
        window.Render()
        times.append(1000 * (time.perf_counter() - start))
    set_camera(renderer, cameras[0])
    window.Render()
    save_png(window, scene["png"])
    print("RESULT median=%.2f" % statistics.median(times))


if __name__ == "__main__":
    main()
