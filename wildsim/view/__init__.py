"""What a person sees of an episode: offscreen rendering to frames and MP4 videos (``render``: the chase view, the
drone's camera, the overlays) and an episode flown live in MuJoCo's viewer (``viewer``)."""
