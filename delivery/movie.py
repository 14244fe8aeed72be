"""Movies from frames with PyAV: GOP-aligned chunks encoded apart, joined by stream copy, audio muxed in.

A movie is cut into chunks whose lengths are whole GOPs. Every chunk starts with a key frame and
its GOPs are closed (no picture refers across a GOP's start: x265's open GOPs and scene-cut key
frames are turned off, so a chunk's GOPs are exactly the one-pass encode's), so chunks encoded on
different workers join into one stream by copying their packets and shifting their timestamps by
the chunk's start. The joined file is written and verified under a temporary name and renamed
only when it passes (projections.files.atomic_path).

Example
-------
>>> [(c.start, c.frames[0], len(c)) for c in plan_chunks(range(1, 101), 48, 24)]
[(0, 1, 48), (48, 49, 48), (96, 97, 4)]
"""
from __future__ import annotations

import heapq
import os
import warnings
from dataclasses import dataclass
from fractions import Fraction
from typing import Iterable, Iterator, Sequence

import numpy as np

from projections.files import atomic_path, overlapping_paths

from .codecs import CODECS, bit_depth, is_rgb
from .colour import coded_frame, colour_tags, picture
from .errors import DeliveryInputError, DeliverySpecError, DeliveryWarning, EncodeError, VerificationError
from .spec import Chunk, MovieDeliverable, parse_bitrate

__all__ = ["plan_chunks", "encode_chunk", "join_chunks", "encode_movie", "ChunkResult", "MovieResult", "MUXERS"]

#: PyAV/FFmpeg muxer names by the movie's extension.
MUXERS = {"mp4": "mp4", "mov": "mov", "mkv": "matroska", "nut": "nut"}
#: Audio codec per container: AAC for delivery MP4, 24-bit PCM in masters (MOV), FLAC in archives (MKV).
_AUDIO = {"mp4": ("aac", "fltp", 320_000), "mov": ("pcm_s24le", "s32", None), "mkv": ("flac", "s32", None)}

os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its configuration to stderr otherwise (1: errors only)


def plan_chunks(frames: Iterable[int], chunk: int | None, gop: int) -> tuple[Chunk, ...]:
    """Cut ``frames`` (the job's frame numbers, in movie order) into chunks of ``chunk`` frames, a multiple of ``gop``.

    A ``chunk`` that is not a multiple of ``gop`` is rounded up to one (the spec check refuses it first);
    None is 8 GOPs (``MovieDeliverable.chunk``'s default).
    """
    frames = tuple(int(f) for f in frames)
    chunk = 8 * gop if chunk is None else chunk
    if chunk < 1 or gop < 1:
        raise DeliverySpecError("chunk", f"chunk and gop must be positive, got chunk {chunk}, gop {gop}")
    size = -(-chunk // gop) * gop
    return tuple(Chunk(i, start, frames[start:start + size]) for i, start in enumerate(range(0, len(frames), size)))


@dataclass(frozen=True)
class ChunkResult:
    path: str
    frames: int
    first_frame: int


@dataclass(frozen=True)
class MovieResult:
    path: str
    frames: int
    duration: Fraction  # seconds
    warnings: tuple[str, ...] = ()
    report: object | None = None  # the VerifyReport when verified


# ---------------------------------------------------------------- encoding

def _codec_options(movie: MovieDeliverable, threads: int) -> dict[str, str]:
    spec = movie.spec
    opts = dict(spec.options)
    gop = movie.gop_frames()
    if spec.crf is not None and movie.bitrate is None:
        opts["crf"] = str(movie.crf if movie.crf is not None else spec.crf)
    preset = movie.preset or spec.preset
    if spec.encoder == "libx264":
        opts["preset"] = preset
        opts["x264-params"] = f"keyint={gop}:min-keyint={gop}:scenecut=0:open-gop=0"
    elif spec.encoder == "libx265":
        opts["preset"] = preset
        params = f"keyint={gop}:min-keyint={gop}:scenecut=0:open-gop=0:log-level=error"
        if threads:
            params += f":pools={threads}:frame-threads={min(threads, 2) if threads > 1 else 1}"
        opts["x265-params"] = params
    elif spec.encoder == "libsvtav1":
        opts["preset"] = preset
        params = f"keyint={gop}:scd=0"
        if threads:
            params += f":lp={threads}"
        opts["svtav1-params"] = params
    elif spec.encoder == "libvpx-vp9":
        opts.update({"cpu-used": preset, "deadline": "good", "row-mt": "1", "keyint_min": str(gop)})
        if movie.bitrate is None:
            opts["b"] = "0"  # constant quality
    return opts


#: Most frames an encoder delays a picture's decode time behind its presentation (x264/x265 allow 16 B-frames).
_MAX_REORDER = 64


class _Encoder:
    """One open output: frames in (as integer RGB code values), packets muxed."""

    def __init__(self, path: str, movie: MovieDeliverable, width: int, height: int, threads: int, ext: str):
        import av

        self.movie, self.path = movie, path
        spec = movie.spec
        pix = movie.pixel_format()
        self.rgb = is_rgb(pix)
        self.range = movie.colour_range()
        tags = colour_tags(movie.colour, self.range, self.rgb)
        try:
            self.container = av.open(path, "w", format=MUXERS[ext])
            stream = self.container.add_stream(spec.encoder, rate=movie.rate())
            stream.width, stream.height, stream.pix_fmt = width, height, pix
            stream.time_base = 1 / movie.rate()
            cc = stream.codec_context
            cc.gop_size = movie.gop_frames()
            if spec.intra_only:
                cc.max_b_frames = 0
            for key, value in tags.items():
                setattr(cc, key, value)
            if movie.bitrate is not None:
                cc.bit_rate = parse_bitrate(movie.bitrate)
            if threads:
                cc.thread_count = threads
            if spec.container == "mp4" and spec.encoder == "libx265":
                stream.codec_tag = "hvc1"  # what Apple's players (and most dome servers) expect in MP4
            stream.options = _codec_options(movie, threads)
            self.stream = stream
        except (av.FFmpegError, ValueError) as exc:
            self.close_quietly()
            raise EncodeError(path, f"cannot open the {spec.encoder} encoder at {width}×{height} {pix}: {exc}") from None
        self.tags = tags
        self.count = self.packets = 0
        self.last_dts: int | None = None
        self.frame_time = 1 / movie.rate()
        self.threads = threads

    def add(self, codes: np.ndarray) -> None:
        import av

        frame = coded_frame(codes, self.stream.pix_fmt, self.range, transfer=self.movie.colour,
                            threads=self.threads or None)
        frame.pts = self.count
        # In frames (1/fps), not the stream's time base: the muxer changes that when it writes its header.
        frame.time_base = self.frame_time
        self.count += 1
        try:
            self._mux(self.stream.encode(frame))
        except av.FFmpegError as exc:
            raise EncodeError(self.path, f"encoding frame {self.count - 1} failed: {exc}") from None

    def _mux(self, packets) -> None:
        for packet in packets:
            if self.movie.spec.intra_only:
                # One packet a frame, in order; prores_ks (FFmpeg 8 through PyAV) hands them out with pts 0.
                packet.pts = packet.dts = self.packets
                packet.duration = 1
                packet.time_base = self.frame_time
            elif packet.pts is not None and (packet.dts is None or packet.dts > packet.pts
                                             or packet.pts - packet.dts > _MAX_REORDER
                                             or (self.last_dts is not None and packet.dts <= self.last_dts)):
                # libx265 flushing a stream of 1 or 2 frames hands out uninitialised decode times (seen:
                # -171798691880, 1461130552087661399); such short streams are never reordered, so the
                # decode order is the presentation order: the next tick, never after the picture itself.
                packet.dts = packet.pts if self.last_dts is None else min(packet.pts, self.last_dts + 1)
            if packet.dts is not None:
                self.last_dts = packet.dts
            self.packets += 1
            self.container.mux(packet)

    def finish(self) -> None:
        import av

        try:
            self._mux(self.stream.encode(None))
            self.container.close()
        except av.FFmpegError as exc:
            raise EncodeError(self.path, f"finishing the movie failed: {exc}") from None

    def close_quietly(self) -> None:
        try:
            self.container.close()
        except Exception:  # noqa: BLE001 - already failing; the temporary file is removed by atomic_path
            pass


def _pictures(frame_paths: Sequence, movie: MovieDeliverable, bits: int) -> Iterator[np.ndarray]:
    """The delivered pictures in order; the first one fixes the size the rest must have."""
    from .colour import resize

    first = size = None
    for sources in frame_paths:
        codes = picture(sources, transfer=movie.colour, bits=bits, stereo=movie.stereo, native=True)
        packed = (codes.shape[1], codes.shape[0])
        if first is None:
            first = packed
            view = (packed[0] // (2 if movie.stereo == "side_by_side" else 1),
                    packed[1] // (2 if movie.stereo == "top_bottom" else 1))
            size = movie.output_size(*view)
        elif packed != first:
            raise DeliveryInputError(_first_path(sources), f"is {packed[0]}×{packed[1]}, but the movie's first "
                                                           f"frame is {first[0]}×{first[1]}")
        yield codes if size == packed else resize(codes, *size)


def _flat(frame_paths: Sequence) -> list[str]:
    return [os.fspath(p) for sources in frame_paths
            for p in ([sources] if isinstance(sources, (str, os.PathLike)) else sources)]


def _refuse_overlap(out: str, inputs: Sequence[str]) -> None:
    clash = overlapping_paths([out], inputs)
    if clash:
        raise DeliveryInputError(out, f"is also an input ({clash[0][1]}); write the movie elsewhere")


def _first_path(sources) -> str:
    return os.fspath(sources if isinstance(sources, (str, os.PathLike)) else sources[0])


def _check_codec(movie: MovieDeliverable, *, skip: tuple[str, ...] = ()) -> None:
    problems = [p for p in movie.validate() if p[0] not in skip]
    if problems:
        field, message = problems[0]
        raise DeliverySpecError(field, message)


def encode_chunk(frame_paths: Sequence, out: str | os.PathLike, movie: MovieDeliverable, first_frame: int = 0,
                 *, threads: int | None = None) -> ChunkResult:
    """Encode one chunk's frames (in order) into ``out`` (``movie.chunk_extension()``'s container); atomic.

    ``first_frame`` is the job's number of the first frame (kept in the file's metadata and in errors).
    ``threads`` overrides ``movie.threads``. The chunk's timestamps start at 0; ``join_chunks`` places it.
    """
    _check_codec(movie, skip=("audio",))  # a chunk needs no audio (the worker may not even see the track)
    if not frame_paths:
        raise DeliverySpecError("frames", f"chunk from frame {first_frame} has no frames")
    out = os.fspath(out)
    _refuse_overlap(out, _flat(frame_paths))
    threads = movie.threads if threads is None else threads
    ext = movie.chunk_extension()
    with atomic_path(out, keep_extension=False) as tmp:
        encoder = None
        try:
            for codes in _pictures(frame_paths, movie, movie.bits()):
                if encoder is None:
                    encoder = _Encoder(tmp, movie, codes.shape[1], codes.shape[0], threads, ext)
                    encoder.container.metadata["comment"] = f"tgs-farm chunk from frame {first_frame}"
                encoder.add(codes)
            encoder.finish()
        except BaseException:
            if encoder is not None:
                encoder.close_quietly()
            raise
    return ChunkResult(out, len(frame_paths), first_frame)


# ---------------------------------------------------------------- joining

def _open_input(path: str):
    import av

    if not os.path.isfile(path):
        raise DeliveryInputError(path, "no such file")
    try:
        return av.open(path)
    except av.FFmpegError as exc:
        raise DeliveryInputError(path, f"cannot read: {exc}") from None


def _video_packets(chunk_paths: Sequence[str], out_stream, rate: Fraction, counts: list[int]) -> Iterator:
    """Every chunk's packets in order, timestamps shifted by the frames before it; ``counts`` gets each chunk's frames."""
    import av

    start = 0
    first = None
    for path in chunk_paths:
        container = _open_input(path)
        try:
            stream = container.streams.video[0]
            cc = stream.codec_context
            signature = (cc.name, cc.width, cc.height, cc.pix_fmt, bytes(cc.extradata or b""))
            if first is None:
                first = signature
            elif signature[:4] != first[:4]:
                raise EncodeError(path, f"this chunk is {signature[1]}×{signature[2]} {signature[0]} {signature[3]}, "
                                        f"the first is {first[1]}×{first[2]} {first[0]} {first[3]}: re-encode it")
            elif signature[4] != first[4]:
                raise EncodeError(path, "this chunk's codec headers differ from the first chunk's (other encoder "
                                        "settings): re-encode it")
            tb = stream.time_base
            shift = Fraction(start) / rate / tb  # whole ticks except in Matroska's milliseconds: rounded there
            n = 0
            try:
                for packet in container.demux(stream):
                    if packet.dts is None and packet.pts is None:
                        continue  # the demuxer's end-of-stream marker
                    packet.pts = round(packet.pts + shift)
                    packet.dts = round(packet.dts + shift)
                    packet.stream = out_stream
                    n += 1
                    yield (packet.dts * tb, 0, n, packet)
            except av.FFmpegError as exc:
                raise DeliveryInputError(path, f"cannot read chunk: {exc}") from None
            counts.append(n)
            start += n
        finally:
            container.close()


def _audio_frames(path: str, rate: int, layout: str, fmt: str, frame_size: int, samples: int) -> Iterator:
    """The track at ``path`` as frames of ``frame_size`` samples, trimmed or padded with silence to ``samples``."""
    import av
    from av.audio.fifo import AudioFifo

    container = _open_input(path)
    try:
        if not container.streams.audio:
            raise DeliveryInputError(path, "has no audio track")
        resampler = av.AudioResampler(format=fmt, layout=layout, rate=rate)
        fifo = AudioFifo()
        done = 0
        try:
            decoded = container.decode(audio=0)
            for frame in decoded:
                frame.pts = None
                for f in resampler.resample(frame):
                    fifo.write(f)
                while fifo.samples >= frame_size and done < samples:
                    take = min(frame_size, samples - done)
                    out = fifo.read(take)
                    out.pts = done
                    done += take
                    yield out
                if done >= samples:
                    return
            for f in resampler.resample(None):
                fifo.write(f)
        except av.FFmpegError as exc:
            raise DeliveryInputError(path, f"cannot decode audio: {exc}") from None
        while done < samples:  # the track ended early: what is left, then silence
            take = min(frame_size, samples - done)
            have = min(take, fifo.samples)
            out = fifo.read(have) if have else None
            if have < take:
                pad = _silence(fmt, layout, take - have)
                if out is not None:
                    pad = np.concatenate([out.to_ndarray(), pad], axis=1)
                out = av.AudioFrame.from_ndarray(pad, format=fmt, layout=layout)
                out.sample_rate = rate
            out.pts = done
            done += take
            yield out
    finally:
        container.close()


def _silence(fmt: str, layout: str, samples: int) -> np.ndarray:
    """Zero samples in the array shape ``AudioFrame.from_ndarray`` takes (planar: channels × n; packed: 1 × n·channels)."""
    import av

    channels = len(av.AudioLayout(layout).channels)
    dtype = {"fltp": np.float32, "flt": np.float32, "s16": np.int16, "s16p": np.int16, "s32": np.int32,
             "s32p": np.int32}[fmt]
    planar = av.AudioFormat(fmt).is_planar
    return np.zeros((channels, samples) if planar else (1, samples * channels), dtype=dtype)


def _audio_length(path: str) -> tuple[int, int, str]:
    """(samples, sample rate, channel layout) of a track, counted by decoding (headers can be wrong)."""
    import av

    container = _open_input(path)
    try:
        if not container.streams.audio:
            raise DeliveryInputError(path, "has no audio track")
        stream = container.streams.audio[0]
        rate = stream.codec_context.sample_rate
        # A WAV says only "2 channels"; encoders want a named layout: the default one for that many (stereo).
        layout = {1: "mono", 2: "stereo", 6: "5.1", 8: "7.1"}.get(len(stream.codec_context.layout.channels),
                                                                  stream.codec_context.layout.name)
        try:
            n = sum(frame.samples for frame in container.decode(audio=0))
        except av.FFmpegError as exc:
            raise DeliveryInputError(path, f"cannot decode audio: {exc}") from None
        return n, rate, layout
    finally:
        container.close()


def _audio_packets(output, path: str, container_ext: str, picture_seconds: Fraction, frame_seconds: Fraction,
                   notes: list[str]) -> Iterator:
    have, rate, layout = _audio_length(path)
    want = round(picture_seconds * rate)
    if abs(have - want) > frame_seconds * rate:
        what = "longer" if have > want else "shorter"
        note = (f"{path}: the audio is {float(Fraction(have, rate)):.3f} s, {what} than the picture's "
                f"{float(picture_seconds):.3f} s by more than a frame; it was {'trimmed' if have > want else 'padded with silence'}")
        notes.append(note)
        warnings.warn(note, DeliveryWarning, stacklevel=3)
    codec, fmt, bitrate = _AUDIO[container_ext]
    stream = output.add_stream(codec, rate=rate)
    stream.layout = layout
    stream.format = fmt
    if bitrate:
        stream.bit_rate = bitrate
    stream.time_base = Fraction(1, rate)
    stream.codec_context.open()
    frame_size = stream.codec_context.frame_size or 4096
    tb = stream.time_base

    def packets():
        n = 0
        for frame in _audio_frames(path, rate, layout, fmt, frame_size, want):
            frame.time_base = tb
            for packet in stream.encode(frame):
                n += 1
                yield (packet.dts * packet.time_base, 1, n, packet)
        for packet in stream.encode(None):
            n += 1
            yield (packet.dts * packet.time_base, 1, n, packet)

    return stream, packets()


def join_chunks(chunk_paths: Sequence[str | os.PathLike], out: str | os.PathLike, movie: MovieDeliverable,
                audio: str | os.PathLike | None = None, *, verify: Sequence | None = None) -> MovieResult:
    """Join encoded chunks (in order) into ``out`` by stream copy, with ``audio`` (default ``movie.audio``) muxed in.

    ``verify``: the movie's frame sources; when given, the joined file is checked with ``verify_movie``
    before it takes its name, and a failure raises ``VerificationError`` leaving ``out`` as it was.
    """
    import av

    _check_codec(movie)
    paths = [os.fspath(p) for p in chunk_paths]
    if not paths:
        raise DeliverySpecError("chunk", "no chunks to join")
    out = os.fspath(out)
    audio = os.fspath(audio) if audio is not None else movie.audio
    if audio is not None and not os.path.isfile(audio):
        raise DeliveryInputError(audio, "no such file (the movie's audio)")
    _refuse_overlap(out, paths + ([audio] if audio else []) + (_flat(verify) if verify is not None else []))
    rate = movie.rate()
    ext = movie.container()
    notes: list[str] = []
    with atomic_path(out) as tmp:
        template = _open_input(paths[0])
        output = av.open(tmp, "w", format=MUXERS[ext],
                         options={"movflags": "+faststart+write_colr"} if ext in ("mp4", "mov") else {})
        try:
            first = template.streams.video[0]
            out_video = output.add_stream_from_template(first, opaque=True)
            # The template copies the codec parameters but not what a muxer derives from the encoder:
            # the fourcc (ProRes 4444 is ap4h, not the default apch; HEVC in MP4 hvc1) and the colour tags,
            # which NUT chunks do not carry and Matroska/MOV write from the stream, not the bitstream.
            out_video.codec_context.codec_tag = first.codec_context.codec_tag
            for key, value in colour_tags(movie.colour, movie.colour_range(), is_rgb(movie.pixel_format())).items():
                setattr(out_video.codec_context, key, value)
            template.close()
            counts: list[int] = []
            # Frames are counted from the chunks' headers first: the audio's length must be known before muxing.
            total = sum(_count_frames(p) for p in paths)
            streams = [_video_packets(paths, out_video, rate, counts)]
            if audio is not None:
                _, audio_packets = _audio_packets(output, audio, ext, Fraction(total) / rate, 1 / rate, notes)
                streams.append(audio_packets)
            for _, _, _, packet in heapq.merge(*streams, key=lambda item: item[:3]):
                output.mux(packet)
            output.close()
        except av.FFmpegError as exc:
            try:
                output.close()
            except Exception:  # noqa: BLE001 - already failing
                pass
            raise EncodeError(out, f"joining the chunks failed: {exc}") from None
        except BaseException:
            try:
                output.close()
            except Exception:  # noqa: BLE001 - already failing
                pass
            raise
        if sum(counts) != total:
            raise EncodeError(out, f"the chunks hold {sum(counts)} packets but {total} frames")
        report = None
        if verify is not None:
            from .verify import verify_movie

            report = verify_movie(tmp, verify, movie, audio=audio)
            if not report.ok:
                raise VerificationError(out, report.problems)
    return MovieResult(out, total, Fraction(total) / rate, tuple(notes), report)


def _count_frames(path: str) -> int:
    container = _open_input(path)
    try:
        stream = container.streams.video[0]
        return sum(1 for p in container.demux(stream) if p.size)
    finally:
        container.close()


def encode_movie(frame_paths: Sequence, out: str | os.PathLike, movie: MovieDeliverable,
                 audio: str | os.PathLike | None = None, *, workdir: str | os.PathLike | None = None,
                 threads: int | None = None, verify: bool = True) -> MovieResult:
    """The whole movie in this process: chunks as ``plan_chunks`` cuts them, joined and (``verify``) verified.

    Chunk files go to ``workdir`` (default: beside ``out``, removed afterwards).
    """
    import shutil
    import tempfile

    _check_codec(movie)
    out = os.fspath(out)
    frame_paths = list(frame_paths)
    chunks = plan_chunks(range(len(frame_paths)), movie.chunk, movie.gop_frames())
    own = workdir is None
    work = tempfile.mkdtemp(prefix=f".{os.path.basename(out)}.chunks-", dir=os.path.dirname(os.path.abspath(out))) \
        if own else os.fspath(workdir)
    try:
        paths = []
        for c in chunks:
            path = os.path.join(work, movie.chunk_filename(c))
            encode_chunk([frame_paths[i] for i in c.frames], path, movie, c.start, threads=threads)
            paths.append(path)
        return join_chunks(paths, out, movie, audio, verify=frame_paths if verify else None)
    finally:
        if own:
            shutil.rmtree(work, ignore_errors=True)
